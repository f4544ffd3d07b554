"""Open a page in headless Chromium and report its images as the browser decoded them.

The page is served from its directory on a local HTTP server beside a small
harness page that loads it in an iframe (same origin) and, once everything has
loaded, writes each image's ``complete``, ``naturalWidth`` and ``naturalHeight``
into its own DOM, which ``chromium --dump-dom`` prints.
"""

from __future__ import annotations

import functools
import http.server
import json
import re
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

HARNESS = """<!DOCTYPE html><html><body><iframe id="page" src="{name}" width="1200" height="900"></iframe>
<script>
window.addEventListener("load", () => {{
  const doc = document.getElementById("page").contentDocument;
  const images = Array.from(doc.images).map(i => ({{complete: i.complete, width: i.naturalWidth, height: i.naturalHeight}}));
  const out = document.createElement("pre"); out.id = "images"; out.textContent = JSON.stringify(images);
  document.body.appendChild(out);
}});
</script></body></html>"""

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--virtual-time-budget=20000", "--dump-dom"]


def images_in_page(chromium: str, page: Path) -> list[dict]:
    """``[{"complete", "width", "height"}]`` of every ``<img>`` of ``page``, in order."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "site"
        shutil.copytree(page.parent, root)
        (root / "_harness.html").write_text(HARNESS.format(name=page.name))
        handler = functools.partial(_Quiet, directory=str(root))
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        thread = threading.Thread(target=server.serve_forever, daemon=True)
        thread.start()
        try:
            url = f"http://127.0.0.1:{server.server_address[1]}/_harness.html"
            out = subprocess.run([chromium, *FLAGS, f"--user-data-dir={tmp}/profile", url],
                                 capture_output=True, text=True, timeout=120).stdout
        finally:
            server.shutdown()
            server.server_close()
    m = re.search(r'<pre id="images">(.*?)</pre>', out, re.S)
    assert m, f"the harness did not report (chromium printed {len(out)} characters)"
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:
        pass
