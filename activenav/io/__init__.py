"""Files, in one place: atomic writes (`atomic`), versioned checkpoints (`checkpoint`), the
torch-free reader of checkpoint weights (`tensorfile`) and the digests that tell model files apart
(`model_files`)."""
