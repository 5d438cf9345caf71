"""`--cpu_bf16 auto|on|off` for the training CLIs (`distnav train`, `train-doors`,
`train-ssc`): a bf16 Lightning precision on a CPU without bf16 kernels becomes 32-true.

The configs ask for `trainer.precision: bf16-mixed`, which the CPUs they were tuned on run
about twice as fast as fp32; an AVX2-only CPU runs it 8.5x slower than fp32
(model/precision.py). With "auto" (the default) the precision stays as asked where bf16 is
native and becomes 32-true elsewhere, said on stderr and saved in the run's config.yaml (the
resolved config) and the export's provenance; "on" keeps bf16 whatever the CPU, "off"
always trains a bf16 config in fp32 on a CPU. GPU runs are never changed.
"""

from __future__ import annotations

import sys

import torch

from model.precision import resolve_cpu_bf16

BF16_PRECISIONS = ("bf16-mixed", "bf16-true", "bf16")


def add_cpu_bf16_argument(parser) -> None:
    parser.add_argument("--cpu_bf16", type=str, default="auto",
                        help="a bf16 trainer.precision on a CPU: auto (kept where the CPU has bf16 kernels, "
                             "else 32-true), on (kept), off (32-true); see model/train/cpu_precision.py")


def runs_on_cpu(accelerator) -> bool:
    """Whether Lightning's `accelerator` setting puts the run on the CPU."""
    if not isinstance(accelerator, str):
        return False  # an Accelerator object: the user's choice, left alone
    if accelerator == "cpu":
        return True
    return accelerator == "auto" and not torch.cuda.is_available() and not torch.backends.mps.is_available()


def cpu_precision(asked: str, setting: str = "auto") -> str:
    """The precision a CPU run trains (or validates) in when `asked` for: 32-true in place
    of a bf16 precision where `setting` turns bf16 off on this CPU, else `asked`."""
    native = resolve_cpu_bf16(setting)  # checks the setting, whatever is asked
    return "32-true" if str(asked) in BF16_PRECISIONS and not native else str(asked)


def apply_cpu_bf16(cfg) -> str | None:
    """On the subcommand's parsed config (jsonargparse Namespace): replace a bf16 precision
    by 32-true where `cfg.cpu_bf16` says so for a CPU run; the message said, or None."""
    setting, asked = cfg.get("cpu_bf16", "auto"), str(cfg.trainer.precision)
    resolved = cpu_precision(asked, setting)  # checks the setting, on a GPU run too
    if not runs_on_cpu(cfg.trainer.accelerator) or resolved == asked:
        return None
    cfg.trainer.precision = resolved
    why = "this CPU has no bf16 kernels (AVX2 only), where bf16 is about 8x slower than fp32" if setting == "auto" else "--cpu_bf16 off"
    msg = f"[train] trainer.precision {asked} -> 32-true: {why} (model/train/cpu_precision.py; --cpu_bf16 on keeps bf16)"
    print(msg, file=sys.stderr)
    return msg
