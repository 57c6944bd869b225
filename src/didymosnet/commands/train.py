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
    _check_run_dir(run_dir, args.config, conf, args.resume)
    row = train(conf, run_dir, resume=args.resume, progress=not args.quiet)
    print(f"done: {run_dir}  val FPR95 {row.get('val_fpr95', float('nan')):.2f}%")
    return 0


def _check_run_dir(run_dir, config, conf: dict, resume: bool) -> None:
    """One UserError line when the run would write over what it reads: a weights or data file of the config
    that is one of the run's own files (``model.pt``, ``checkpoint.pt``, ``epoch_NNN.pt``, …), the config
    itself as ``RUN/config.yaml`` of a new run (replaced by its resolved form), or a fresh run in a folder
    that holds weights but no checkpoint (someone's ``model.pt``)."""
    from pathlib import Path

    from ..errors import UserError
    from ..train.trainer import CHECKPOINT

    run_dir = Path(run_dir).resolve()
    if not run_dir.is_dir():
        return
    d = conf.get("data", {})
    train = d.get("train")
    reads = [*(train if isinstance(train, list) else [train]), d.get("val")]
    reads += [conf.get(s, {}).get("weights") for s in ("init", "distill")]
    for r in reads:
        if r is None or str(r).startswith("pretrained:"):
            continue
        p = Path(r).resolve()
        if p.parent == run_dir and (p.suffix in (".pt", ".csv", ".jsonl") or p.name == "config.yaml"):
            raise UserError(f"{r} is in --run-dir {run_dir}, which this run writes; copy it elsewhere or use another --run-dir")
    if resume:
        return
    if Path(config).resolve() == run_dir / "config.yaml":
        raise UserError(f"{config} is the run's own record, which a new run replaces; copy it elsewhere or pass --resume")
    if not (run_dir / CHECKPOINT).exists() and any(run_dir.glob("*.pt")):
        raise UserError(f"{run_dir} holds weights but no checkpoint; a new run would replace them: use another --run-dir")
