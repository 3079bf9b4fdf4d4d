#!/usr/bin/env bash
# Peer comparison of brickcast with VTK's vtkFixedPointVolumeRayCastMapper.
#
#   bench/peers/run.sh [vtk_compare.py options]     e.g.  --phantom 0   --volumes embryo
#
# First use: makes bench/peers/.venv (python3 -m venv; vtk + numpy from PyPI), then finds an
# offscreen OpenGL backend for VTK (EGL first, then OSMesa; installs Mesa's EGL/OSMesa with
# apt-get only when neither works and we are root), then runs vtk_compare.py.
# Environment: VTK_VERSION (default 9.7.2), VTK_DEFAULT_OPENGL_WINDOW (skip the probe),
# PYTHON (default python3).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
VENV="$HERE/.venv"
VTK_VERSION="${VTK_VERSION:-9.7.2}"
PYTHON="${PYTHON:-python3}"

# ---- virtual environment --------------------------------------------------------------------
if ! [ -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import vtk, numpy" 2>/dev/null; then
    echo "run.sh: creating $VENV (vtk==$VTK_VERSION, numpy)" >&2
    if ! "$PYTHON" -m venv "$VENV" 2>/dev/null; then
        # Debian's python3 without ensurepip
        if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
            apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv
            "$PYTHON" -m venv "$VENV"
        else
            echo "run.sh: python3 -m venv failed (install python3-venv)" >&2; exit 1
        fi
    fi
    "$VENV/bin/pip" install --quiet --disable-pip-version-check "vtk==$VTK_VERSION" numpy
fi
PY="$VENV/bin/python"

# ---- brickcast --------------------------------------------------------------------------------
BC="$REPO/target/release/brickcast"
if ! [ -x "$BC" ]; then
    echo "run.sh: building brickcast (cargo build --release -p brickcast)" >&2
    (cd "$REPO" && cargo build --release -p brickcast)
fi

# ---- offscreen OpenGL backend ------------------------------------------------------------------
# Renders a small volume with the fixed-point mapper offscreen and checks that the frame is not
# empty and that VTK really made the window class asked for.
probe() {
    VTK_DEFAULT_OPENGL_WINDOW="$1" timeout 120 "$PY" - "$1" <<'EOF' >/dev/null 2>&1
import sys, numpy as np, vtk
from vtk.util import numpy_support as ns
want = sys.argv[1]
img = vtk.vtkImageData(); img.SetDimensions(16, 16, 16)
img.GetPointData().SetScalars(ns.numpy_to_vtk(np.full(16**3, 200, np.uint8), deep=True))
m = vtk.vtkFixedPointVolumeRayCastMapper(); m.SetInputData(img)
otf = vtk.vtkPiecewiseFunction(); otf.AddPoint(0, 0); otf.AddPoint(255, 1)
ctf = vtk.vtkColorTransferFunction(); ctf.AddRGBPoint(0, 0, 0, 0); ctf.AddRGBPoint(255, 1, 1, 1)
p = vtk.vtkVolumeProperty(); p.SetScalarOpacity(otf); p.SetColor(ctf)
v = vtk.vtkVolume(); v.SetMapper(m); v.SetProperty(p)
r = vtk.vtkRenderer(); r.AddVolume(v)
w = vtk.vtkRenderWindow(); w.SetOffScreenRendering(1); w.AddRenderer(r); w.SetSize(32, 32)
w.Render()
if w.GetClassName() != want:
    sys.exit(f"got {w.GetClassName()}")
g = vtk.vtkWindowToImageFilter(); g.SetInput(w); g.ReadFrontBufferOff(); g.Update()
a = ns.vtk_to_numpy(g.GetOutput().GetPointData().GetScalars())
sys.exit(0 if a.max() > 0 else "empty frame")
EOF
}

pick_backend() {
    for b in vtkEGLRenderWindow vtkOSOpenGLRenderWindow; do
        if probe "$b"; then echo "$b"; return 0; fi
    done
    return 1
}

if [ -z "${VTK_DEFAULT_OPENGL_WINDOW:-}" ]; then
    if ! BACKEND="$(pick_backend)"; then
        if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
            echo "run.sh: no offscreen OpenGL backend works; installing Mesa EGL/OSMesa" >&2
            apt-get update -qq
            DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
                libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 >&2
            BACKEND="$(pick_backend)" || {
                echo "run.sh: VTK cannot render offscreen (tried EGL and OSMesa)" >&2; exit 1; }
        else
            echo "run.sh: VTK cannot render offscreen; as root: apt-get install libegl1" \
                 "libegl-mesa0 libgl1-mesa-dri libosmesa6" >&2
            exit 1
        fi
    fi
    export VTK_DEFAULT_OPENGL_WINDOW="$BACKEND"
fi
echo "run.sh: VTK offscreen window: $VTK_DEFAULT_OPENGL_WINDOW" >&2

cd "$REPO"
exec "$PY" "$HERE/vtk_compare.py" "$@"
