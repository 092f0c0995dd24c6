"""``contactplan dataset``: validate, merge, preview or hash demonstration datasets."""

from __future__ import annotations

import json
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("dataset", help="validate, merge, preview or hash datasets made by contactplan generate")
    actions = p.add_subparsers(dest="action", required=True)
    v = actions.add_parser("validate", help="check a dataset as Diffusion Policy / LeRobot read it; exit 1 on an error")
    v.add_argument("dir", type=Path)
    m = actions.add_parser("merge", help="merge datasets (shards) into a new one, in the order given")
    m.add_argument("out", type=Path)
    m.add_argument("dirs", type=Path, nargs="+")
    w = actions.add_parser("preview", help="PNG grid of a few episodes' first and last frames and paths")
    w.add_argument("dir", type=Path)
    w.add_argument("--out", type=Path, default=None, help="PNG file (default DIR/preview.png)")
    w.add_argument("--episodes", type=int, default=6, help="episodes shown (default 6)")
    h = actions.add_parser("hash", help="content hash: equal for datasets with the same content")
    h.add_argument("dir", type=Path)


def run(args) -> int:
    if args.action == "validate":
        from contactplan.datagen.validate import validate

        report = validate(args.dir)
        print(json.dumps(report.to_json()))
        return 0 if report.ok else 1
    if args.action == "merge":
        from contactplan.datagen.merge import merge

        print(json.dumps(merge(args.out, args.dirs)))
        return 0
    if args.action == "preview":
        from contactplan.datagen.preview import preview

        print(json.dumps({"preview": str(preview(args.dir, args.out, args.episodes))}))
        return 0
    from contactplan.datagen.hashing import content_hash

    print(json.dumps({"dataset": str(args.dir), "content_hash": content_hash(args.dir)}))
    return 0
