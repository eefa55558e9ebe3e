"""A click UI for keypoints without a window system: a small web page on 127.0.0.1.

``collect_clicks`` serves the goal image; the user clicks K points in a browser on the same
machine (or through an SSH tunnel) and presses "Done"; the page posts the (u, v) pixels back.
"""
from __future__ import annotations

import base64
import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Callable

import cv2
import numpy as np

from tkc.errors import InputError
from tkc.types import Image

PAGE = """<!doctype html><html><head><meta charset="utf-8"><title>tkc demo: click {k} keypoints</title>
<style>body{{font-family:sans-serif}} #wrap{{position:relative;display:inline-block}}
.kp{{position:absolute;width:12px;height:12px;margin:-8px 0 0 -8px;border:2px solid #ff0;border-radius:50%;
color:#ff0;font-size:13px;text-indent:14px;line-height:0}}</style></head><body>
<p>Click {k} keypoints on distinctive places of the goal image ({w}x{h} px, shown x{s}), then press Done.</p>
<div id="wrap"><img id="im" src="data:image/png;base64,{png}" width="{ws}" height="{hs}"></div>
<p><button id="undo">Undo</button> <button id="done">Done</button> <span id="msg"></span></p>
<script>
const pts=[], S={s}, K={k}, wrap=document.getElementById('wrap'), msg=document.getElementById('msg');
function draw(){{document.querySelectorAll('.kp').forEach(e=>e.remove());
 pts.forEach((p,i)=>{{const d=document.createElement('div');d.className='kp';d.textContent=i;
 d.style.left=((p[0]+0.5)*S)+'px';d.style.top=((p[1]+0.5)*S)+'px';wrap.appendChild(d);}});
 msg.textContent=pts.length+' of '+K;}}
document.getElementById('im').onclick=e=>{{if(pts.length<K){{const r=e.target.getBoundingClientRect();
 pts.push([(e.clientX-r.left)/S-0.5,(e.clientY-r.top)/S-0.5]);draw();}}}};
document.getElementById('undo').onclick=()=>{{pts.pop();draw();}};
document.getElementById('done').onclick=()=>{{if(pts.length!=K){{msg.textContent='click '+K+' points first';return;}}
 fetch('/keypoints',{{method:'POST',headers:{{'Content-Type':'application/json'}},body:JSON.stringify({{keypoints:pts}})}})
 .then(r=>r.text()).then(t=>{{msg.textContent=t;}});}};
draw();
</script></body></html>"""


def page_html(image: Image, k: int, scale: int = 2) -> str:
    ok, png = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR))
    assert ok
    h, w = image.shape[:2]
    return PAGE.format(k=k, w=w, h=h, s=scale, ws=w * scale, hs=h * scale, png=base64.b64encode(png.tobytes()).decode())


def collect_clicks(image: Image, k: int = 2, timeout_s: float = 600.0, port: int = 0,
                   echo: Callable[[str], None] = print, scale: int = 2) -> np.ndarray:
    """Serve the click page on 127.0.0.1 and wait for ``k`` keypoints ``[k, 2]`` (u, v) px.

    Raises:
        InputError: no answer within ``timeout_s``.
    """
    html = page_html(image, k, scale).encode()
    h, w = image.shape[:2]
    result: dict[str, np.ndarray] = {}
    done = threading.Event()

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args: object) -> None:  # quiet
            pass

        def _reply(self, code: int, body: bytes, ctype: str = "text/plain; charset=utf-8") -> None:
            self.send_response(code)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def do_GET(self) -> None:  # noqa: N802
            self._reply(200, html, "text/html; charset=utf-8")

        def do_POST(self) -> None:  # noqa: N802
            try:
                data = json.loads(self.rfile.read(int(self.headers.get("Content-Length", 0))))
                kp = np.asarray(data["keypoints"], dtype=np.float64)
                if kp.shape != (k, 2) or not np.all((kp >= 0) & (kp <= [w - 1, h - 1])):
                    raise ValueError
            except (ValueError, KeyError, TypeError, json.JSONDecodeError):
                self._reply(400, f"send exactly {k} points inside the {w}x{h} image".encode())
                return
            result["kp"] = kp
            self._reply(200, b"keypoints received; you can close this page")
            done.set()

    server = ThreadingHTTPServer(("127.0.0.1", port), Handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    echo(f"open http://127.0.0.1:{server.server_address[1]}/ and click {k} keypoints "
         f"(waiting up to {timeout_s:g} s; from another machine: ssh -L {server.server_address[1]}:127.0.0.1:"
         f"{server.server_address[1]} THIS_HOST)")
    try:
        if not done.wait(timeout_s):
            raise InputError(f"no keypoints were clicked within {timeout_s:g} s; rerun, or give --keypoints 'u,v;u,v'")
    finally:
        server.shutdown()
        server.server_close()
    return result["kp"]
