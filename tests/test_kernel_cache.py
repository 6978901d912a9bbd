"""The kernel cache never runs machine code compiled from other sources and recovers from
damaged files (issue 9).  Each case runs a fresh interpreter on the smallest kernel there
is, the ISA atmosphere, so a compile costs about a second."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import flightdyn

PACKAGE = Path(flightdyn.__file__).parent
PROGRAM = "from flightdyn.atmosphere import isa; print(repr(float(isa(1000.0)[0])))"


def run(cache, pythonpath=None):
    env = {**os.environ, "FLIGHTDYN_CACHE_DIR": str(cache)}
    if pythonpath:
        env["PYTHONPATH"] = str(pythonpath)
    p = subprocess.run([sys.executable, "-c", PROGRAM], capture_output=True, text=True,
                       env=env, timeout=300, cwd=pythonpath or None)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    return float(p.stdout), p.stderr


@pytest.fixture
def package_copy(tmp_path):
    """A copy of the package whose sources a test may edit."""
    root = tmp_path / "src"
    shutil.copytree(PACKAGE, root / "flightdyn",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    return root


def edit_t0(root, t0):
    import re
    path = root / "flightdyn" / "atmosphere.py"
    text, count = re.subn(r"(?m)^T0 = [0-9.]+ ", f"T0 = {t0} ", path.read_text(), count=1)
    assert count == 1
    path.write_text(text)


def in_tree_cache_files(root):
    return sorted(p.name for p in root.rglob("*.nb[ic]"))


@pytest.mark.parametrize("where", ["proc", "under a file"])
def test_unwritable_cache_compiles_uncached_with_a_warning(where, tmp_path, package_copy):
    (tmp_path / "file").write_text("x")
    cache = {"proc": Path("/proc/flightdyn-cache"), "under a file": tmp_path / "file" / "c"}[where]
    value, err = run(cache, package_copy)
    assert value == pytest.approx(288.15 - 6.5, abs=1e-12)
    assert "warning: the kernel cache directory" in err and "cannot be written" in err
    assert err.count("\n") == 1
    assert in_tree_cache_files(package_copy) == []        # no fall-back to __pycache__


def test_edited_sources_with_an_unwritable_cache_run_the_new_code(tmp_path, package_copy):
    """The audit's case: a source edit while the cache cannot be written ran the old code
    (qbar 22 Pa off).  Each run computes from the sources it has."""
    cache = Path("/proc/flightdyn-cache")
    assert run(cache, package_copy)[0] == pytest.approx(281.65, abs=1e-12)
    edit_t0(package_copy, 300.0)
    assert run(cache, package_copy)[0] == pytest.approx(293.5, abs=1e-12)


def test_edited_sources_with_a_writable_cache_run_the_new_code(tmp_path, package_copy):
    cache = tmp_path / "cache"
    assert run(cache, package_copy) == (pytest.approx(281.65, abs=1e-12), "")
    edit_t0(package_copy, 300.0)
    assert run(cache, package_copy)[0] == pytest.approx(293.5, abs=1e-12)
    assert len(list(cache.glob("kernels-*"))) == 2          # one directory per source hash


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory):
    cache = tmp_path_factory.mktemp("warm") / "cache"
    value, err = run(cache)
    assert err == ""
    return cache, value


def _truncate(raw):
    return raw[: len(raw) // 2]


def _zero(raw):
    return bytes(len(raw))


def _scramble(raw):
    mid = len(raw) // 2
    return raw[:mid] + bytes(b ^ 0x5A for b in raw[mid: mid + 64]) + raw[mid + 64:]


@pytest.mark.parametrize("damage, kind", [(_truncate, "nbi"), (_zero, "nbc"),
                                          (_scramble, "nbc"), (_scramble, "nbi")],
                         ids=["truncated index", "zeroed data", "scrambled data",
                              "scrambled index"])
def test_corrupt_cache_files_are_discarded_and_recompiled(damage, kind, warm_cache, tmp_path):
    warm, expected = warm_cache
    cache = tmp_path / "cache"
    shutil.copytree(warm, cache)
    files = sorted(cache.rglob(f"*.{kind}"))
    assert files
    for f in files:
        f.write_bytes(damage(f.read_bytes()))
    value, err = run(cache)
    assert value == expected
    notices = err.splitlines()
    assert notices and all("notice: discarded a corrupt kernel cache file" in n and
                           "recompiling" in n for n in notices), err
    assert run(cache) == (expected, "")                   # recovered: cached again, silent


def test_the_compile_notice_names_real_cached_entry_points():
    """Every entry point the CLI may announce ("compiling, first run only: ...") is a cached
    numba kernel whose index file `uncached` looks for, and a campaign announces the batch
    it flies: the flat one, the closed-loop one with an FCS, the control-law one of a law
    campaign (it named the flat kernels for all three before)."""
    import importlib
    from types import SimpleNamespace
    from flightdyn.campaign.law import LawCampaignSpec
    from flightdyn.cli import _campaign_kernels
    from flightdyn.dynamics import KERNELS
    for name in KERNELS:
        module, function = name.split(".")
        package = "disturbances" if module == "kernels" else "dynamics"
        kernel = getattr(importlib.import_module(f"flightdyn.{package}.{module}"), function)
        assert kernel._cache._cache_file._index_name.startswith(f"{name}-"), name
    law = LawCampaignSpec.__new__(LawCampaignSpec)
    assert _campaign_kernels(law, distributed=False) == ("round_earth.rhs",
                                                         "round_fcs.batch_parallel")
    assert _campaign_kernels(SimpleNamespace(fcs=object()), distributed=True) == (
        "integrators.outputs_at", "fcs_kernel.cl_batch_serial")
    assert _campaign_kernels(SimpleNamespace(fcs=None), distributed=False) == (
        "integrators.outputs_at", "batch.batch_parallel")
    for spec in (law, SimpleNamespace(fcs=None)):
        assert set(_campaign_kernels(spec, distributed=True)) <= set(KERNELS)
