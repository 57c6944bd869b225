"""``didymosnet data [NAME]``: where the bundled real frames are (they install with the package)."""

NAME = "data"
HELP = "print where bundled real data is (tag: OSIRIS-REx TAG frames, near_msi: NEAR MSI FITS, tag_gif: the whole TAG sequence)"
EPILOG = """examples:
  didymosnet data                  # every bundled data set, one 'name<TAB>folder<TAB>files' line each
  didymosnet data tag              # the folder (or file) only, for the shell:
  didymosnet match-images "$(didymosnet data tag)"/tag_00.png "$(didymosnet data tag)"/tag_05.png
"""


def add_arguments(p):
    p.add_argument("name", nargs="?", help="tag, near_msi or tag_gif (default: list all)")


def run(args) -> int:
    from ..data import DATASETS
    from ..errors import UserError

    if args.name is None:
        from ..data import TAG_GIF, TAG_HELDOUT_FRAMES, TAG_TRAIN_FRAMES

        for k, d in DATASETS.items():
            if d.is_file():
                print(
                    f"{k}\t{d}\t42 frames (training 0-{TAG_TRAIN_FRAMES[-1]}, held out "
                    f"{TAG_HELDOUT_FRAMES[0]}-{TAG_HELDOUT_FRAMES[-1]} every 2nd)"
                    if d == TAG_GIF
                    else f"{k}\t{d}"
                )
                continue
            n = len([f for f in d.iterdir() if f.suffix.lower() in (".png", ".fit", ".fits")])
            print(f"{k}\t{d}\t{n} images")
        return 0
    if args.name not in DATASETS:
        raise UserError(f"unknown data set {args.name!r}; valid: {', '.join(DATASETS)}")
    print(DATASETS[args.name])
    return 0
