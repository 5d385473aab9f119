"""Every tick path reproduces its recorded closed-loop traces (tests/traces.py) to 1e-9."""

import numpy as np
import pytest

import traces


CASES = [(name, path) for name, paths in traces.PATHS.items() for path in paths]


@pytest.mark.parametrize("name,path", CASES, ids=[f"{n}-{p}" for n, p in CASES])
def test_trace_reproduced(name, path):
    f = traces.trace_file(name, path)
    assert f.is_file(), f"{f.name} missing: record it with 'python tests/traces.py record {name}'"
    with np.load(f) as z:
        cpu = str(z["cpu"])
    if cpu != traces.cpu_signature():
        pytest.skip(f"{f.name} was recorded on another CPU ({cpu}); float kernels differ")
    if path == "core":
        from viip import core
        if not core.AVAILABLE:
            pytest.skip(f"the compiled core is not available ({core.status()})")
    field, diff = traces.compare(name, path)
    assert diff <= traces.TOLERANCE, f"{name} on the {path} path: {field} differs by {diff:.3g} from the trace"
