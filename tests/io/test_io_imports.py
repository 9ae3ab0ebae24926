"""Layering: vestim.io imports the base modules only (errors, checks, layout, constants), never the physics."""

import ast
import subprocess
import sys
from pathlib import Path

import vestim.io

IO_DIR = Path(vestim.io.__file__).parent
BASE_MODULES = {"vestim.errors", "vestim.checks", "vestim.layout", "vestim.constants"}


def _allowed(module: str) -> bool:
    return module in BASE_MODULES or module == "vestim.io" or module.startswith("vestim.io.")


def test_io_source_imports_only_base_modules():
    """Every import statement in vestim/io, including those inside functions."""
    for path in sorted(IO_DIR.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module] if node.module != "vestim" else [f"vestim.{alias.name}" for alias in node.names]
            else:
                assert not (isinstance(node, ast.ImportFrom) and node.level), f"{path.name}:{node.lineno}: relative import"
                continue
            for name in names:
                assert not name.startswith("vestim") or _allowed(name), f"{path.name}:{node.lineno}: imports {name}"


# Without vestim/__init__.py (which imports vestim.physics.params for the public API): the
# modules io itself loads, while reading a log through a column map.
PROBE = """
import importlib.util, sys, types
package = types.ModuleType("vestim")
package.__path__ = list(importlib.util.find_spec("vestim").submodule_search_locations)
sys.modules["vestim"] = package
import vestim.io.files, vestim.io.columns, vestim.io.readers, vestim.io.log_checks, vestim.io.logs
path, mapping = sys.argv[1], sys.argv[2]
log = vestim.io.logs.read_log(path, vestim.io.columns.load_column_map(mapping), wheel_radius=0.3)
assert log.synthesize == ("omega_rl",), log.synthesize
print("\\n".join(sorted(name for name in sys.modules if name.startswith("vestim."))))
"""


def test_reading_a_log_loads_no_physics(tmp_path):
    import pandas as pd

    from vestim.layout import LOG_REQUIRED

    path = tmp_path / "drive.csv"
    pd.DataFrame({name: [0.0, 0.01, 0.02] if name == "t" else [0.1] * 3 for name in LOG_REQUIRED}).to_csv(path, index=False)
    mapping = tmp_path / "map.toml"
    mapping.write_text("[columns.omega_fl]\nname = 'omega_fl'\nunit = 'km/h'\n[columns.omega_rl]\nsynthesize = 'free-rolling'\n")
    result = subprocess.run([sys.executable, "-c", PROBE, str(path), str(mapping)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    loaded = result.stdout.split()
    assert "vestim.io.logs" in loaded
    assert [name for name in loaded if not _allowed(name)] == []
