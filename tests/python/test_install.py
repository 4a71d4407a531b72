"""`cmake --install` puts an importable package into site-packages under the prefix."""
import shutil
import subprocess
import sys

from conftest import BUILD_DIR, require, run


def test_installed_package_imports_without_the_build_tree(tmp_path):
    cmake = shutil.which("cmake")
    require(cmake is not None, "cmake on PATH")
    cache = (BUILD_DIR / "CMakeCache.txt").read_text()
    install_dir = next(line.split("=", 1)[1] for line in cache.splitlines()
                       if line.startswith("SDDPG_PYTHON_INSTALL_DIR:"))
    prefix = tmp_path / "prefix"
    run([cmake, "--install", BUILD_DIR, "--prefix", prefix])
    package = prefix / install_dir / "sddpg_loihi"
    assert (package / "__init__.py").is_file() and (package / "__init__.pyi").is_file()
    out = subprocess.run(
        [sys.executable, "-c", "import sddpg_loihi as sl; print(sl.__file__, sl.Program.__name__)"],
        capture_output=True, text=True, cwd=tmp_path, env={"PYTHONPATH": str(prefix / install_dir)},
        timeout=120)
    assert out.returncode == 0, out.stderr
    assert str(package) in out.stdout
