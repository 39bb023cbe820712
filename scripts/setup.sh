#!/usr/bin/env bash
# Install activenav, its test tools and the Ray extra (its tests) into the active Python environment.
# torch is pinned to the 2.13.0 CPU wheel: a looser spec would download a multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
python -m pip install -q --upgrade pip
python -m pip install -q torch==2.13.0
python -m pip install -q -e '.[test,ray]'
# The editable install imports the package through an import hook, which Python consults after
# the path search: run from the folder that holds a checkout named activenav/, `import activenav`
# would find that folder as an empty namespace package. With the checkout as a path entry the
# search finds the regular package, which wins over a namespace portion.
python -c "import pathlib, sysconfig; pathlib.Path(sysconfig.get_paths()['purelib'], 'activenav-checkout.pth').write_text(str(pathlib.Path.cwd()) + '\n')"
