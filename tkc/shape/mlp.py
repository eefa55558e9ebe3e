"""A small multilayer perceptron colour(+position) -> surface gradient model, fitted with torch,
evaluated with numpy.

Inputs per pixel: the colour change ``(image - background) / 64`` (RGB) and the normalised
position ``(x, y)`` in [-1, 1] (:func:`tkc.shape.model.positions`); ReLU hidden layers; outputs
the slopes ``(gx, gy)`` (mm/mm).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tkc.shape.model import COLOUR_SCALE, positions

#: hidden layer widths (16 x 16: 0.6k multiply-adds per pixel, inside the 15 ms frame budget).
HIDDEN = (16, 16)
STEPS = 1500
BATCH = 4096


@dataclass
class MlpModel:
    """``layers``: ``[(W [in, out], b [out]), ...]`` float32, 5 inputs, 2 outputs."""

    layers: list[tuple[np.ndarray, np.ndarray]]

    kind = "mlp"

    @classmethod
    def fit(cls, diff: np.ndarray, xy: np.ndarray, grad: np.ndarray, weight: np.ndarray | None = None,
            hidden: tuple[int, ...] = HIDDEN, steps: int | None = None, seed: int = 0) -> "MlpModel":
        """Adam on the (weighted) squared slope error, mini-batches of :data:`BATCH`, cosine-decayed rate."""
        import torch  # import-inside: torch loads only when an MLP is fitted

        steps = STEPS if steps is None else int(steps)
        gen = torch.Generator().manual_seed(seed)
        x = torch.tensor(np.concatenate([np.asarray(diff) / COLOUR_SCALE, np.asarray(xy)], 1), dtype=torch.float32)
        y = torch.tensor(np.asarray(grad), dtype=torch.float32)
        wt = torch.ones(len(x)) if weight is None else torch.tensor(np.asarray(weight), dtype=torch.float32)
        dims = [5, *hidden, 2]
        lin = []
        for i in range(len(dims) - 1):
            m = torch.nn.Linear(dims[i], dims[i + 1])
            with torch.no_grad():  # seeded initialisation, independent of torch's global generator
                bound = 1.0 / dims[i] ** 0.5
                m.weight.uniform_(-bound, bound, generator=gen)
                m.bias.uniform_(-bound, bound, generator=gen)
            lin.append(m)
        params = [p for m in lin for p in m.parameters()]
        opt = torch.optim.Adam(params, lr=3e-3)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)

        def net(a):
            for i, m in enumerate(lin):
                a = m(a)
                if i < len(lin) - 1:
                    a = torch.relu(a)
            return a

        for _ in range(steps):
            idx = torch.randint(0, len(x), (min(BATCH, len(x)),), generator=gen)
            loss = (wt[idx, None] * (net(x[idx]) - y[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
        return cls([(m.weight.detach().numpy().T.astype(np.float32).copy(),
                     m.bias.detach().numpy().astype(np.float32).copy()) for m in lin])

    def predict(self, diff: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """``[N, 2]`` slopes for ``diff [N, 3]`` (levels) at ``xy [N, 2]``."""
        a = np.concatenate([np.asarray(diff, np.float32) / np.float32(COLOUR_SCALE), np.asarray(xy, np.float32)], 1)
        for i, (w, b) in enumerate(self.layers):
            a = a @ w + b
            if i < len(self.layers) - 1:
                np.maximum(a, 0, out=a)
        return a

    def predict_factored(self, diff: np.ndarray, idx: np.ndarray, h: int, w: int) -> np.ndarray:
        """The slopes at the flat pixel indices ``idx`` of an ``h x w`` frame (as :meth:`PolyModel.predict_factored`)."""
        cache = self.__dict__.setdefault("_xy", {})
        if (h, w) not in cache:
            cache[(h, w)] = positions(h, w).astype(np.float32)
        return self.predict(diff, cache[(h, w)][idx])

    def as_dict(self) -> dict:
        return {"kind": self.kind, "layers": [{"weight": np.round(w, 7).tolist(), "bias": np.round(b, 7).tolist()}
                                              for w, b in self.layers]}

    @classmethod
    def from_dict(cls, d: dict) -> "MlpModel":
        layers = [(np.asarray(l["weight"], np.float32), np.asarray(l["bias"], np.float32)) for l in d["layers"]]
        dims = [5] + [w.shape[-1] if w.ndim == 2 else -1 for w, _ in layers]
        ok = bool(layers) and dims[-1] == 2 and all(
            w.ndim == 2 and w.shape[0] == dims[i] and b.shape == (w.shape[1],) and np.all(np.isfinite(w))
            and np.all(np.isfinite(b)) for i, (w, b) in enumerate(layers))
        if not ok:
            raise ValueError(f"MLP layers of shapes {[(w.shape, b.shape) for w, b in layers]} (expected 5 inputs, "
                             f"2 outputs, each weight [in, out] with a bias [out], finite)")
        return cls(layers)
