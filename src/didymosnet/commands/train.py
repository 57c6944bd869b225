"""``didymosnet train CONFIG``: train a zoo model on a patch dataset."""

NAME = "train"
HELP = "train a descriptor model from a YAML config (checkpoints, metrics, resume)"
EPILOG = """example:
  didymosnet train configs/didymosnet_bennu_quick.yaml --run-dir runs/didymosnet_bennu_quick
  didymosnet train configs/didymosnet_bennu_quick.yaml --run-dir runs/didymosnet_bennu_quick --resume

The config names the model, the data and every hyper-parameter; unset keys take
the paper's defaults (Adam, lr 0.01, 512 pairs per batch, 200 epochs).
"""


from ._args import positive_int


def add_arguments(p):
    p.add_argument("config", help="YAML config file")
    p.add_argument("--run-dir", help="output folder (default: runs/<config name>)")
    p.add_argument("--resume", action="store_true", help="continue from the run's last checkpoint")
    p.add_argument("--epochs", type=positive_int, help="override train.epochs")
    p.add_argument("--device", help="override train.device (auto, cpu, cuda)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    from pathlib import Path

    from ..train.config import load_config, resolve_config
    from ..train.trainer import train

    conf = load_config(args.config)
    over = {}
    if args.epochs is not None:
        over.setdefault("train", {})["epochs"] = args.epochs
    if args.device is not None:
        over.setdefault("train", {})["device"] = args.device
    if over:
        conf = resolve_config(conf, **over)
    run_dir = Path(args.run_dir or Path("runs") / Path(args.config).stem)
    row = train(conf, run_dir, resume=args.resume, progress=not args.quiet)
    print(f"done: {run_dir}  val FPR95 {row.get('val_fpr95', float('nan')):.2f}%")
    return 0
