"""Regenerate the README's screenshot of the rerun viewer (docs/img/rerun_viewer.png).

Records one simulated run with ``viz=rerun viz.save=...``, serves it with rerun's own web viewer
(``rerun --serve-web``, loopback only) and screenshots that in headless Chromium (software
WebGL). Needs ``pip install rerun-sdk playwright`` and Debian's ``chromium``. The report.html
screenshots come from ``TKC_SCREENSHOT_DIR=docs/img pytest tests/tkc/test_report_html.py``.

    python tools/viz_screenshots.py [--out docs/img/rerun_viewer.png] [--task gear] [--seed 0]
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default=str(REPO / "docs" / "img" / "rerun_viewer.png"))
    p.add_argument("--task", default="gear")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--wait", type=float, default=25.0, help="seconds for the web viewer to load and render")
    p.add_argument("--chromium", default="/usr/bin/chromium")
    a = p.parse_args()
    import rerun_cli  # the viewer binary shipped with rerun-sdk
    from playwright.sync_api import sync_playwright

    viewer = Path(rerun_cli.__file__).with_name("rerun")
    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "run.rrd"
        subprocess.run([str(Path(sys.executable).with_name("tkc")), "run", f"task={a.task}", f"seed={a.seed}", "viz=rerun",
                        f"viz.save={rrd}", f"hydra.run.dir={tmp}/run"], check=True)
        server = subprocess.Popen([str(viewer), "--serve-web", str(rrd), "--bind", "127.0.0.1", "--web-viewer-port", "9090"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            time.sleep(4)
            with sync_playwright() as pw:
                b = pw.chromium.launch(executable_path=a.chromium, args=[
                    "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"])
                page = b.new_page(viewport={"width": 1600, "height": 1000})
                page.goto("http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy")
                time.sleep(a.wait)
                Path(a.out).parent.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=a.out)
                b.close()
        finally:
            server.terminate()
            server.wait(timeout=10)
    print(f"screenshot: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
