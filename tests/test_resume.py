"""A training killed by its process id in the middle of an epoch and started again ends with
the same weights as one that was never interrupted: the checkpoint restores every random
state and the shuffling order, not only the weights and the optimiser."""

import os
import signal
import subprocess
import sys
import time

import torch
from omegaconf import OmegaConf
from test_training import train_cfg  # noqa: F401 - the module's fixture, reused

DRIVER = """
import os, sys, time
from omegaconf import OmegaConf
from ehil.training import stages
from ehil.training.modules import ClassifierModule

cfg = OmegaConf.load(sys.argv[1])
if len(sys.argv) > 2:  # stall in the second epoch's second batch and say where, to be killed there
    step = ClassifierModule.training_step
    def stalling(self, batch, i):
        if self.current_epoch == 1 and i == 1:
            with open(sys.argv[2], "w") as f:
                f.write(str(os.getpid()))
            time.sleep(600)
        return step(self, batch, i)
    ClassifierModule.training_step = stalling
stages.train_phase(cfg)
"""


def run(cfg_path, *args, wait=True):
    cmd = [sys.executable, "-c", DRIVER, str(cfg_path), *map(str, args)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if wait:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err[-3000:]
    return proc


def test_a_training_killed_mid_epoch_resumes_to_the_uninterrupted_weights(train_cfg, tmp_path):  # noqa: F811
    def cfg_for(name):
        cfg = OmegaConf.merge(train_cfg, {
            "train": {"out_dir": str(tmp_path / name / "models"), "checkpoints_dir": str(tmp_path / name / "ckpt"),
                      "batch_size": 16, "epochs": {"phase": 3}}})  # several batches an epoch; augmentation on
        path = tmp_path / f"{name}.yaml"
        OmegaConf.save(cfg, path)
        return path

    run(cfg_for("uninterrupted"))
    killed = cfg_for("killed")
    marker = tmp_path / "stalled"
    proc = run(killed, marker, wait=False)
    deadline = time.time() + 240
    while not marker.exists():
        assert proc.poll() is None, proc.stderr.read()[-3000:]
        assert time.time() < deadline, "the training never reached its second epoch"
        time.sleep(0.2)
    os.kill(int(marker.read_text()), signal.SIGKILL)
    proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert list((tmp_path / "killed" / "ckpt").rglob("last.ckpt")), "no checkpoint to resume from"
    assert not (tmp_path / "killed" / "models" / "phase" / "model.pt").exists()
    run(killed)  # started again: resumes from the end of the first epoch
    a = torch.load(tmp_path / "uninterrupted" / "models" / "phase" / "model.pt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "killed" / "models" / "phase" / "model.pt", weights_only=True)["state_dict"]
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a), max(float((a[k].float() - b[k].float()).abs().max()) for k in a)
