"""Batch throughput: 20 figures (12.4k vertices) + the wave motion -> .glb and .usdc, validated.

``python bench/batch_bench.py``: the local process pool with 1 and 2 workers, and a Dask
LocalCluster with 2 workers on loopback. Prints assets per minute.
"""
from __future__ import annotations

import json
import logging
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def main() -> None:
    logging.getLogger("distributed").setLevel(logging.WARNING)
    from toolkit import io
    from toolkit.batch import Job, run_batch
    from toolkit.creation import humanoid
    from toolkit.model import Asset

    library = Path(tempfile.mkdtemp(prefix="toolkit-batch-bench-"))
    body = humanoid()
    asset = Asset(skeleton=body.skeleton, meshes=body.meshes, skins=body.skins)
    jobs = []
    for k in range(20):
        path = library / f"fig{k:02d}.glb"
        io.write(asset, path)
        jobs.append(Job(input=str(path), formats=("glb", "usdc"), motion=str(REPO / "fixtures" / "motions" / "wave.csv"),
                        validate=True))
    rows = {}
    for label, workers, scheduler in (("pool-1", 1, None), ("pool-2", 2, None), ("dask-local-2", 2, "local")):
        out = Path(tempfile.mkdtemp(prefix="toolkit-batch-out-"))
        start = time.perf_counter()
        results = run_batch(jobs, out, workers=workers, scheduler=scheduler)
        seconds = time.perf_counter() - start
        assert all(r.status == "done" for r in results), [r.error for r in results if r.error]
        rows[label] = {"seconds": round(seconds, 2), "assets_per_minute": round(len(jobs) / seconds * 60, 1)}
        print(f"{label:13s} {seconds:6.2f} s  {rows[label]['assets_per_minute']:7.1f} assets/min")
    print(json.dumps({"benchmark": "batch", "jobs": len(jobs), **rows}))


if __name__ == "__main__":
    main()
