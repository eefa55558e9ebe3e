"""The config walk of ``tkc run``: which modules a config value passes through on its way from the
command line to the object that uses it.

Runs ``tkc run task=gear`` in this process with marked values (``descriptor.stride=5``,
``loop.tau_mm=0.2468``, ``loop.max_iters=1``) and records, for every Python call until the loop
starts, the module of each function whose arguments hold a marked value (as itself, in a mapping,
an OmegaConf node, a dataclass, a model or an object attribute, up to three levels deep)::

    python tools/config_walk.py            # per value: N modules, then their names; the functions

Counts tkc's and its plugins' modules and, separately, the libraries (hydra, omegaconf, pydantic).
"""
from __future__ import annotations

import dataclasses
import sys
import tempfile
from pathlib import Path
from typing import Any

MARKS = {"descriptor.stride": 5, "loop.tau_mm": 0.2468}
OWN = ("tkc", "tkc_")
LIBS = ("hydra", "omegaconf", "pydantic", "pydantic_core")


def _holds(v: Any, key: str, want: Any, depth: int = 0) -> bool:
    if depth > 3:
        return False
    if type(v) is type(want) and v == want:
        return True
    try:
        if isinstance(v, dict) or type(v).__name__ == "DictConfig":
            items = list(v.items()) if len(v) < 200 else []
            return any((str(k) == key and type(x) is type(want) and x == want) or _holds(x, key, want, depth + 1)
                       for k, x in items if isinstance(x, (dict, list, tuple)) or str(k) == key
                       or type(x).__name__ in ("DictConfig", "ListConfig") or dataclasses.is_dataclass(x)
                       or hasattr(x, "model_fields"))
        if isinstance(v, (list, tuple)) and len(v) < 50:
            return any(_holds(x, key, want, depth + 1) for x in v if not isinstance(x, (int, float, str)))
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            return any(f.name == key and getattr(v, f.name, None) == want or
                       _holds(getattr(v, f.name, None), key, want, depth + 1) for f in dataclasses.fields(v))
        d = getattr(v, "__dict__", None)
        if isinstance(d, dict) and depth < 2 and not isinstance(v, type):
            return (key in d and type(d[key]) is type(want) and d[key] == want) or \
                any(_holds(x, key, want, depth + 1) for x in list(d.values())[:50]
                    if isinstance(x, dict) or dataclasses.is_dataclass(x))
    except Exception:  # noqa: BLE001 - an object that cannot be looked into holds nothing we count
        return False
    return False


def main() -> int:
    from tkc import loop
    from tkc.cli import main as tkc_main

    seen: dict[str, list[str]] = {k: [] for k in MARKS}
    funcs: dict[str, list[str]] = {k: [] for k in MARKS}
    leaf = {k: k.rsplit(".", 1)[1] for k in MARKS}

    class Stop(Exception):
        pass

    def prof(frame: Any, event: str, arg: Any) -> None:
        if event != "call":
            return
        mod = frame.f_globals.get("__name__", "")
        if not mod.startswith(OWN + LIBS):
            return
        loc = frame.f_locals
        fn = f"{mod}.{frame.f_code.co_name}"
        for k, want in MARKS.items():
            if fn in funcs[k]:
                continue
            if any(_holds(v, leaf[k], want) for n, v in loc.items() if n != "self") or \
                    ("self" in loc and mod.startswith(OWN) and _holds(loc["self"], leaf[k], want, 1)):
                funcs[k].append(fn)
                if mod not in seen[k]:
                    seen[k].append(mod)

    real_run = loop.run

    def stop_at_loop(*a: Any, **k: Any) -> Any:
        sys.setprofile(None)
        raise Stop

    loop.run = stop_at_loop  # the walk ends where the closed loop starts (the values are in their objects)
    with tempfile.TemporaryDirectory() as d:
        sys.setprofile(prof)
        try:
            tkc_main(["run", "task=gear", "loop.max_iters=1", *(f"{k}={v}" for k, v in MARKS.items()),
                      f"hydra.run.dir={Path(d) / 'run'}"])
        except Stop:
            pass
        finally:
            sys.setprofile(None)
            loop.run = real_run
        # the pipeline and rig are built inside loop.run: build them the same way, traced
        from tkc.app import build_context, build_rig, compose
        from tkc.pipeline import build_pipeline
        from tkc.settings import validate

        cfg = compose("config", ["task=gear", "loop.max_iters=1", *(f"{k}={v}" for k, v in MARKS.items())])
        s = validate(cfg)
        sys.setprofile(prof)
        try:
            ctx = build_context(s, d)
            build_rig(s, ctx)
            build_pipeline(s, ctx)
        finally:
            sys.setprofile(None)
    for k, mods in seen.items():
        own = [m for m in mods if m.startswith(OWN)]
        libs = sorted({m.split(".")[0] for m in mods if not m.startswith(OWN)})
        print(f"{k}: {len(own)} tkc modules ({' -> '.join(own)}); libraries: {', '.join(libs)}")
        checks = [f for f in funcs[k] if f.startswith(OWN)]
        print(f"  {len(checks)} tkc functions: {', '.join(checks)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
