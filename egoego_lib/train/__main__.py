"""``python -m egoego_lib.train MODEL --profile ... --out ...`` (what ``torchrun`` launches for DDP)."""

import tyro

from egoego_lib.train.command import train_command

raise SystemExit(tyro.cli(train_command))
