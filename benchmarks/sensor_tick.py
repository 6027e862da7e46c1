"""How long a ``new_drives`` sensor tick takes over unchanged drives (issue 13, target: <= 1 s for 40
drives of >= 100 MB each).

Makes ``--drives`` drive folders of ``--megabytes`` each in a temporary data root (sparse files by
default, so the disk is not filled; ``--dense`` writes every byte), runs a first tick (which hashes
every video once and stores sizes, mtimes and hashes in the cursor), then ``--ticks`` ticks with
that cursor over the unchanged drives, and prints their times. Then it rewrites one video and
times the tick that re-hashes only that one.

    python benchmarks/sensor_tick.py [--drives 40] [--megabytes 100] [--dense]
"""

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

GLANCES = "start_s,end_s,label\n" + "".join(f"{i},{i + 1},road\n" for i in range(0, 1200, 2))


def make_drives(root: Path, n: int, megabytes: int, dense: bool) -> None:
    block = os.urandom(1 << 20)
    for i in range(n):
        folder = root / f"bench{i:03d}"
        folder.mkdir(parents=True)
        (folder / "glances.csv").write_text(GLANCES)
        with open(folder / "video.mp4", "wb") as f:
            f.write(block[:4096])  # a first byte, as a real video has
            if dense:
                for _ in range(megabytes):
                    f.write(block)
            else:
                f.truncate(megabytes << 20)


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--drives", type=int, default=40)
    parser.add_argument("--megabytes", type=int, default=100)
    parser.add_argument("--ticks", type=int, default=5)
    parser.add_argument("--dense", action="store_true", help="write every byte (not sparse files)")
    args = parser.parse_args()
    if args.drives < 1 or args.ticks < 1:
        parser.error("--drives and --ticks must be at least 1")
    with tempfile.TemporaryDirectory(prefix="sensor-tick-") as tmp:
        os.environ["GAZE_DATA_DIR"] = tmp
        import dagster as dg

        from assets.automation import new_drives
        from assets.resources import Warehouse

        make_drives(Path(tmp) / "drives", args.drives, args.megabytes, args.dense)
        size = sum(p.stat().st_size for p in Path(tmp, "drives").rglob("video.mp4")) / 1e9
        print(f"{args.drives} drives, {size:.1f} GB of video ({'dense' if args.dense else 'sparse'} files)")
        with dg.instance_for_test() as instance:

            def tick(cursor):
                start = time.perf_counter()
                context = dg.build_sensor_context(
                    instance=instance, cursor=cursor, resources={"warehouse": Warehouse()}
                )
                result = new_drives(context)
                return time.perf_counter() - start, result

            first, result = tick(None)
            print(f"first tick (hashes every video): {first:.2f} s, {len(result.run_requests)} run requests")
            cursor = result.cursor
            times = []
            for _ in range(args.ticks):
                seconds, again = tick(cursor)
                assert not again.run_requests, "an unchanged drive was requested again"
                times.append(seconds)
            print(
                f"tick over {args.drives} unchanged drives: median {statistics.median(times):.3f} s, "
                f"max {max(times):.3f} s over {args.ticks} ticks (target <= 1 s): "
                + ("PASS" if max(times) <= 1.0 else "FAIL")
            )
            video = Path(tmp, "drives", f"bench{args.drives - 1:03d}", "video.mp4")  # the last drive
            with open(video, "r+b") as f:
                f.write(b"changed")
            seconds, changed = tick(cursor)
            print(
                f"tick after rewriting one video: {seconds:.2f} s, requests "
                f"{[r.partition_key for r in changed.run_requests]}"
            )
    return 0 if max(times) <= 1.0 else 1


if __name__ == "__main__":
    sys.exit(main())
