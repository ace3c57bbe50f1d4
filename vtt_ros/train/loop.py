"""The training loop: tqdm, TensorBoard, checkpoints with resume, validation with the open-loop metrics, and
torchrun DDP (gloo on CPU). ROS-free; ``vtt-train`` (vtt_ros/train_cli.py) wires it to the logs.
"""

from __future__ import annotations

import math
import os
import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader, DistributedSampler, RandomSampler
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from vtt_ros.bev import BevConfig, bev_preset
from vtt_ros.bev.render import render_rgb
from vtt_ros.metrics.open_loop import open_loop_metrics
from vtt_ros.model.config import ModelConfig
from vtt_ros.model.factory import build_model, count_parameters
from vtt_ros.model.losses import compute_losses
from vtt_ros.train.checkpoint import read_checkpoint, save_checkpoint
from vtt_ros.train.config import TrainConfig
from vtt_ros.train.dataset import SampleDataset

BEST_METRIC = "fde_6s_m"


@dataclass
class Distributed:
    rank: int = 0
    world_size: int = 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def setup_distributed() -> Distributed:
    """torchrun sets WORLD_SIZE / RANK / MASTER_ADDR; gloo works on CPU. Single process otherwise."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Distributed()
    if not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return Distributed(dist.get_rank(), dist.get_world_size())


def pick_device(name: str, ddp: Distributed) -> torch.device:
    """``auto``: one CUDA device per DDP rank when available, else the CPU."""
    if name == "auto":
        name = f"cuda:{ddp.rank % torch.cuda.device_count()}" if torch.cuda.is_available() else "cpu"
    device = torch.device(name)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device '{name}' requested but CUDA is not available (this torch: {torch.__version__})")
    return device


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def model_config(cfg: TrainConfig, bev_cfg: BevConfig) -> ModelConfig:
    return ModelConfig.from_bev_config(bev_cfg, cfg.model_preset, kind=cfg.model_kind, **cfg.model_overrides)


def lr_factor(step: int, total_steps: int, warmup_steps: int) -> float:
    """Linear warm-up, then cosine decay to 5 % of the base rate."""
    if step < warmup_steps:
        return (step + 1) / warmup_steps
    progress = min(1.0, (step - warmup_steps) / max(1, total_steps - warmup_steps))
    return 0.05 + 0.95 * 0.5 * (1.0 + math.cos(math.pi * progress))


class Trainer:
    """Holds the run's state so that it can be checkpointed and resumed at any step."""

    def __init__(self, cfg: TrainConfig, data_hash: str, resume: bool = True) -> None:
        self.cfg = cfg
        self.data_hash = data_hash
        self.ddp = setup_distributed()
        seed_everything(cfg.seed)
        torch.set_num_threads(max(1, cfg.num_threads))
        self.bev_cfg = bev_preset(cfg.data.bev_preset)
        self.model_cfg = model_config(cfg, self.bev_cfg)
        self.out_dir = Path(cfg.out_dir)
        cache = Path(cfg.data.cache_dir)
        self.train_set = SampleDataset(cache, "train", self.model_cfg, cfg.data.train_limit)
        self.val_set = SampleDataset(cache, "val", self.model_cfg, cfg.data.val_limit)
        self.device = pick_device(cfg.device, self.ddp)
        self.model = build_model(self.model_cfg).to(self.device)
        self.optimizer = torch.optim.AdamW(self.model.parameters(), lr=cfg.optim.lr,
                                           weight_decay=cfg.optim.weight_decay)
        self.steps_per_epoch = math.ceil(len(self.train_set) / (cfg.optim.batch_size * self.ddp.world_size))
        self.total_steps = cfg.optim.max_steps or cfg.optim.epochs * self.steps_per_epoch
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(
            self.optimizer, lambda s: lr_factor(s, self.total_steps, cfg.optim.warmup_steps))
        self.epoch, self.step, self.batch_in_epoch = 0, 0, 0
        self.best = math.inf
        self.stale_validations = 0  # validations in a row without a better best (patience)
        self.stop_reason = ""
        self.history: list[dict[str, Any]] = []
        self.train_seconds = 0.0
        if resume and (self.out_dir / "last.pt").is_file():
            self._restore(self.out_dir / "last.pt")
        elif cfg.init_checkpoint:
            self._start_from(Path(cfg.init_checkpoint))
        if self.ddp.world_size > 1:
            ids = [self.device.index] if self.device.type == "cuda" else None
            self.net = DistributedDataParallel(self.model, device_ids=ids)
        else:
            self.net = self.model
        self.writer = SummaryWriter(str(self.out_dir / "tb")) if self.ddp.is_main else None

    # -- checkpoints --------------------------------------------------------------------------------------
    def _start_from(self, path: Path) -> None:
        """A fresh run from ``path``'s weights (fine-tuning): the optimiser, schedule and step start anew."""
        if not path.is_file():
            raise FileNotFoundError(f"init_checkpoint {path} does not exist")
        state = read_checkpoint(path)["state_dict"]
        try:
            self.model.load_state_dict({k: v.to(self.device) for k, v in state.items()})
        except RuntimeError as err:  # another model size / kind / input set: say which, not a torch dump
            raise ValueError(f"init_checkpoint {path} does not fit this run's model "
                             f"({self.cfg.model_kind} '{self.cfg.model_preset}', {self.model_cfg.bev.num_channels} "
                             f"BEV channels, {len(self.model_cfg.state_names)} states): {str(err)[:300]}") from err

    def _restore(self, path: Path) -> None:
        payload = read_checkpoint(path)
        payload["state_dict"] = {k: v.to(self.device) for k, v in payload["state_dict"].items()}
        if payload.get("data_hash") != self.data_hash:
            raise ValueError(f"{path} was trained on data {payload.get('data_hash')}, the cache is "
                             f"{self.data_hash}: use another out_dir or --no-resume")
        self.model.load_state_dict(payload["state_dict"])
        self.optimizer.load_state_dict(payload["optimizer"])
        self.scheduler.load_state_dict(payload["scheduler"])
        self.epoch, self.step = payload["epoch"], payload["step"]
        self.batch_in_epoch = payload["batch_in_epoch"]
        self.best = payload.get("best", math.inf)
        self.stale_validations = payload.get("stale_validations", 0)
        self.history = payload.get("history", [])
        self.train_seconds = payload.get("train_seconds", 0.0)

    def save(self, name: str, metrics: dict[str, float] | None = None) -> None:
        if hasattr(self, "_segment_start"):
            self._tick()
        if not self.ddp.is_main:
            return
        extra = {"train_config": self.cfg.to_dict(), "data_hash": self.data_hash, "epoch": self.epoch,
                 "step": self.step, "batch_in_epoch": self.batch_in_epoch, "best": self.best,
                 "stale_validations": self.stale_validations, "history": self.history, "metrics": metrics or {},
                 "train_seconds": self.train_seconds,
                 "parameters": count_parameters(self.model), "optimizer": self.optimizer.state_dict(),
                 "scheduler": self.scheduler.state_dict()}
        save_checkpoint(self.out_dir / name, self.model, self.model_cfg, self.bev_cfg, extra)

    # -- training -----------------------------------------------------------------------------------------
    def _loader(self, epoch: int) -> DataLoader:
        generator = torch.Generator().manual_seed(self.cfg.seed * 1000 + epoch)  # same order after a resume
        if self.ddp.world_size > 1:
            sampler = DistributedSampler(self.train_set, self.ddp.world_size, self.ddp.rank, shuffle=True,
                                         seed=self.cfg.seed)
            sampler.set_epoch(epoch)
        else:
            sampler = RandomSampler(self.train_set, generator=generator)
        return DataLoader(self.train_set, batch_size=self.cfg.optim.batch_size, sampler=sampler, drop_last=False)

    def _tick(self) -> None:
        """Fold the time since the last tick into ``train_seconds`` (saved, so budgets survive a resume)."""
        now = time.monotonic()
        self.train_seconds += now - self._segment_start
        self._segment_start = now

    def _out_of_time(self) -> bool:
        self._tick()
        budget = self.cfg.optim.time_budget_s
        if budget is None:
            return False
        return self._rank0_decides(self.train_seconds >= budget)  # each rank has its own clock

    def _rank0_decides(self, stop: bool) -> bool:
        """Rank 0's ``stop`` on every rank (DDP): ranks that stop a step apart leave one waiting forever."""
        if self.ddp.world_size == 1:
            return stop
        flag = torch.tensor([int(stop)], device=self.device)
        dist.broadcast(flag, src=0)
        return bool(flag.item())

    def train(self) -> dict[str, Any]:
        """Run until the epochs, max_steps, time budget or patience are spent; returns the final summary."""
        cfg = self.cfg
        self._segment_start = time.monotonic()
        if cfg.optim.patience is not None and cfg.init_checkpoint and self.step == 0 and not self.history:
            # A continued run must beat where it started, not its own first (warm-restart) validation.
            self._validate_and_keep()
        stop = self._patience_spent()
        while self.epoch < cfg.optim.epochs and not stop:
            loader = self._loader(self.epoch)
            bar = tqdm(total=len(loader), initial=self.batch_in_epoch, desc=f"epoch {self.epoch + 1}/"
                       f"{cfg.optim.epochs}", unit="batch", disable=not self.ddp.is_main)
            for i, batch in enumerate(loader):
                if i < self.batch_in_epoch:
                    continue  # resumed mid-epoch: skip what was already trained (same order by seed)
                losses = self._train_step(batch)
                self.batch_in_epoch = i + 1
                bar.update(1)
                if self.step % cfg.log_every == 0:
                    bar.set_postfix(loss=f"{losses['total']:.3f}")
                    self._log_scalars("train", losses)
                if cfg.optim.val_every and self.step % cfg.optim.val_every == 0 and i + 1 < len(loader):
                    self._validate_and_keep()
                    if self._patience_spent():
                        stop = True
                        break
                elif self.step % cfg.checkpoint_every == 0:
                    self.save("last.pt")
                if cfg.optim.max_steps and self.step >= cfg.optim.max_steps:
                    self.stop_reason = f"max_steps {cfg.optim.max_steps}"
                    stop = True
                    break
                if self._out_of_time():
                    self.stop_reason = f"time budget {cfg.optim.time_budget_s:.0f} s"
                    stop = True
                    break
            bar.close()
            if not stop:
                self.epoch += 1
                self.batch_in_epoch = 0
            if not self.history or self.history[-1]["step"] != self.step:
                self._validate_and_keep()
            stop = stop or self._patience_spent()
        if not self.stop_reason:
            self.stop_reason = f"{cfg.optim.epochs} epochs"
        if self.ddp.is_main:
            print(f"training stopped at step {self.step}: {self.stop_reason}; best {BEST_METRIC} {self.best:.3f}",
                  flush=True)
        if self.writer:
            self.writer.close()
        return {"epoch": self.epoch, "step": self.step, "best_" + BEST_METRIC: self.best,
                "history": self.history, "train_seconds": self.train_seconds, "stop_reason": self.stop_reason}

    def _validate_and_keep(self) -> None:
        """Validate, keep best.pt when the best improved, count stale validations, write last.pt."""
        metrics = self.validate()
        self.history.append({"epoch": self.epoch, "step": self.step, **metrics})
        value = metrics.get(BEST_METRIC, math.inf)
        if value < self.best - self.cfg.optim.min_delta_m:
            self.stale_validations = 0
        elif metrics:
            self.stale_validations += 1
        if value < self.best:  # best.pt is the best seen, even when the gain is below min_delta_m
            self.best = value
            self.save("best.pt", metrics)
        self.save("last.pt", metrics)

    def _patience_spent(self) -> bool:
        patience = self.cfg.optim.patience
        if patience is None:
            return False
        if not self._rank0_decides(self.stale_validations >= patience):  # only rank 0 validates
            return False
        self.stop_reason = (f"validation {BEST_METRIC} did not improve by {self.cfg.optim.min_delta_m} m in "
                            f"{self.stale_validations} validations (patience {patience})")
        return True

    def _train_step(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        self.net.train()
        batch = {k: v.to(self.device, non_blocking=True) for k, v in batch.items()}
        output = self.net(batch["bev"], batch["states"])
        losses = compute_losses(output, batch, self.model_cfg)
        self.optimizer.zero_grad(set_to_none=True)
        losses["total"].backward()
        torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.optim.grad_clip)
        self.optimizer.step()
        self.scheduler.step()
        self.step += 1
        return {k: float(v.detach()) for k, v in losses.items()}

    # -- validation ---------------------------------------------------------------------------------------
    @torch.no_grad()
    def validate(self) -> dict[str, float]:
        """Validation loss and the open-loop metrics on the val split (main process only)."""
        if not self.ddp.is_main or len(self.val_set) == 0:
            return {}
        self.model.eval()
        loader = DataLoader(self.val_set, batch_size=self.cfg.optim.batch_size, shuffle=False)
        preds, experts, bevs, occs, costs, targets, totals = [], [], [], [], [], [], []
        for k, batch in enumerate(loader):
            if self.cfg.val_batches is not None and k >= self.cfg.val_batches:
                break
            on_device = {k: v.to(self.device) for k, v in batch.items()}
            out = self.model(on_device["bev"], on_device["states"])
            totals.append(float(compute_losses(out, on_device, self.model_cfg)["total"]))
            preds.append(out.waypoints.cpu().numpy())
            experts.append(batch["expert_waypoints"].numpy())
            bevs.append(batch["bev"].numpy())
            occs.append(batch["future_obstacles"].numpy())
            if out.cost_maps is not None:
                costs.append(out.cost_maps.cpu().numpy())
                targets.append(batch["cost_targets"].numpy())
        metrics = open_loop_metrics(np.concatenate(preds), np.concatenate(experts), np.concatenate(bevs),
                                    np.concatenate(occs), self.bev_cfg, self.model_cfg.dt_s,
                                    np.concatenate(costs) if costs else None,
                                    np.concatenate(targets) if targets else None)
        metrics["val_loss"] = float(np.mean(totals))
        self._log_scalars("val", metrics)
        self._log_images(bevs[0][0], costs[0][0] if costs else None)
        return metrics

    def _log_scalars(self, prefix: str, values: dict[str, float]) -> None:
        if self.writer is None:
            return
        for key, value in values.items():
            self.writer.add_scalar(f"{prefix}/{key}", value, self.step)
        self.writer.add_scalar("lr", self.scheduler.get_last_lr()[0], self.step)

    def _log_images(self, bev: np.ndarray, cost_maps: np.ndarray | None) -> None:
        if self.writer is None:
            return
        self.writer.add_image("val/bev", render_rgb(bev, self.bev_cfg), self.step, dataformats="HWC")
        if cost_maps is not None:
            self.writer.add_image("val/cost_maps", np.concatenate(list(cost_maps), axis=1)[None], self.step,
                                  dataformats="CHW")


def train(cfg: TrainConfig, data_hash: str, resume: bool = True) -> dict[str, Any]:
    """Train (or resume) one run; returns the summary."""
    trainer = Trainer(cfg, data_hash, resume)
    try:
        summary = trainer.train()
        if dist.is_initialized():
            # every rank done before any tears its connections down: one loaded CI run saw rank 1 abort at the
            # end ("terminate called without an active exception", gloo) after rank 0 had finished
            dist.barrier()
        return summary
    finally:
        if dist.is_initialized():
            dist.destroy_process_group()
