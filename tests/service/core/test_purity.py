import subprocess
import sys


def test_core_imports_no_io_frameworks():
    """The planning core imports numpy, scipy and numba, never a framework that does I/O."""
    code = (
        "import sys, service.core.pipeline, service.core.grid, service.core.search;"
        "bad = {'asyncio', 'fastapi', 'pymodbus', 'pybullet', 'onnxruntime', 'uvicorn', 'pydantic', 'httpx', 'torch'};"
        "print(sorted(bad & set(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
