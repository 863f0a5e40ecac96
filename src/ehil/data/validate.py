"""Check a folder of episodes against the episode format before ingesting it.

    python -m ehil.data.validate path/to/episodes

Prints one line per problem (episode, file, field, what is wrong) and exits 1 if any
episode is bad. Reads only; decodes every video frame to catch truncation.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ehil.vocabulary import episode_format as fmt
from ehil.vocabulary.scenes import scene_ids


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path, help="a folder of episode folders (or one episode folder)")
    ap.add_argument("--fps", type=float, default=25.0)
    args = ap.parse_args(argv)
    paths = fmt.find_episodes(args.root)
    if not paths:
        print(f"{args.root}: no episode folders found", file=sys.stderr)
        return 1
    bad = 0
    for p in paths:
        chk = fmt.validate_episode(p, known_scenes=scene_ids(), fps=args.fps, root=args.root)
        if not chk.ok:
            bad += 1
            for problem in chk.problems:
                print(f"{fmt.shown(p)}: {problem}")
    print(f"{len(paths) - bad} of {len(paths)} episodes are valid")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
