"""``gearsim.fem`` without its optional extra: no ``importorskip`` here, so this runs whether
scikit-fem and gmsh are installed or not."""

import subprocess
import sys

PROBE = """
import sys
sys.modules["skfem"] = None   # 'import skfem' now raises ImportError, as without the extra
sys.modules["gmsh"] = None
import gearsim
import gearsim.fem
from gearsim.fem import mesh_gear, tooth_sweep
try:
    mesh_gear(gearsim.preset("seed_dynamics").pinion)
except ImportError as exc:
    print("IMPORT-ERROR", exc)
"""


def test_the_fem_package_imports_without_the_extra_and_names_it():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert "IMPORT-ERROR" in out.stdout and "pip install gearsim[fem]" in out.stdout
