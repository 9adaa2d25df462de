"""An operator who opens the console: every page reached by its links, and every image on them.

``crawl(base, token)`` starts at ``/ui/`` and follows the links under ``/ui/`` breadth first (up
to ``max_pages`` pages, a CSV or a form's target never), fetching each page's images (``<img
src>``) as a browser would, a few requests at a time; it runs in a thread of its own beside a
load test (``fleetrec bench load --console``), or in a process of its own at a lower CPU priority
(``crawl_process``: ``--crawler-nice``), so that what the console costs the robots is measured on
the same server.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext
from html import unescape
from typing import Any
from urllib.parse import urljoin, urlsplit

import httpx

_LINK = re.compile(r'<a\b[^>]*\bhref="([^"]+)"', re.IGNORECASE)
_IMAGE = re.compile(r'<img\b[^>]*\bsrc="([^"]+)"', re.IGNORECASE)
SKIP = ("/ui/logout", ".csv")
"""Links the crawler never follows (a logout would end its session; a CSV is no page)."""
CLICK_TARGETS = ("/ui/matrix/cell",)
"""Links that take the position of a click on their image (``ismap``: a browser adds ``?x,y``),
followed only with a query of their own."""


def _under_ui(base: str, page: str, href: str) -> str | None:
    """The link as a path under /ui (with its query), or None for any other."""
    url = urlsplit(urljoin(base + page, unescape(href)))
    if url.netloc != urlsplit(base).netloc or not url.path.startswith("/ui"):
        return None
    path = url.path + (f"?{url.query}" if url.query else "")
    if any(s in path for s in SKIP) or (url.path in CLICK_TARGETS and not url.query):
        return None
    return path


def login(client: httpx.Client, base: str, token: str) -> None:
    """Sign ``client`` in to the console with an operator token, as its login form does."""
    form = client.get("/ui/login")
    csrf = re.search(r'name="csrf" value="([^"]+)"', form.text)
    if csrf is None:
        raise RuntimeError(f"no login form at {base}/ui/login ({form.status_code})")
    r = client.post("/ui/login", data={"csrf": csrf[1], "token": token}, headers={"Origin": base})
    if r.status_code not in (200, 303):
        raise RuntimeError(f"the console refused the login: {r.status_code} {r.text[:200]}")


def crawl(
    base: str, token: str, *, max_pages: int = 150, parallel: int = 4,
    stop: threading.Event | None = None, client: httpx.Client | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Open the console's pages and images; their counts, failures and times (ms).

    ``client``: the HTTP client to use (a new one for ``base`` if None)."""
    seen, queue = {"/ui/"}, deque(["/ui/"])
    pages: list[float] = []
    images: list[float] = []
    failed: list[str] = []
    t0 = time.perf_counter()
    own = client is None
    http = httpx.Client(base_url=base, timeout=120.0) if client is None else client
    with http if own else nullcontext(http) as client:
        login(client, base, token)

        def get(path: str) -> tuple[str, httpx.Response | None, float]:
            t = time.perf_counter()
            try:
                r = client.get(path)
            except httpx.HTTPError:
                return path, None, time.perf_counter() - t
            return path, r, time.perf_counter() - t

        with ThreadPoolExecutor(parallel) as pool:
            while queue and len(pages) < max_pages and not (stop and stop.is_set()):
                path, r, s = get(queue.popleft())
                if r is None or r.status_code != 200:
                    failed.append(f"{path}: {'no answer' if r is None else r.status_code}")
                    continue
                pages.append(s * 1000)
                text = r.text
                srcs = {p for h in _IMAGE.findall(text) if (p := _under_ui(base, path, h))}
                for src, img, s_img in pool.map(get, sorted(srcs)):
                    if img is None or img.status_code >= 400:
                        failed.append(f"{src}: {'no answer' if img is None else img.status_code}")
                    else:
                        images.append(s_img * 1000)
                for href in _LINK.findall(text):
                    link = _under_ui(base, path, href)
                    if link is not None and link not in seen:
                        seen.add(link)
                        queue.append(link)
    return {
        "pages": len(pages), "images": len(images), "failed": failed[:20],
        "failures": len(failed), "seconds": round(time.perf_counter() - t0, 1),
        "page_max_ms": round(max(pages), 1) if pages else None,
        "image_max_ms": round(max(images), 1) if images else None,
    }  # fmt: skip


def crawl_process(
    base: str, token: str, *, nice: int, max_pages: int = 150
) -> subprocess.Popen[str]:
    """``crawl`` in a process of its own at CPU niceness ``nice`` (``python -m
    fleetrec.bench.crawl``, which lowers its own priority first), its result the JSON line it
    prints (``crawl_result``)."""
    cmd = [sys.executable, "-m", "fleetrec.bench.crawl", base, token, str(nice), str(max_pages)]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)


def crawl_result(proc: subprocess.Popen[str], timeout_s: float = 120.0) -> dict[str, Any]:
    """The result of a ``crawl_process``, once it is done."""
    out, _ = proc.communicate(timeout=timeout_s)
    if proc.returncode != 0 or not out.strip():
        raise RuntimeError(f"the crawl failed (exit status {proc.returncode})")
    result: dict[str, Any] = json.loads(out)
    return result


if __name__ == "__main__":  # BASE TOKEN NICE MAX_PAGES: crawl_process's child
    os.nice(int(sys.argv[3]))
    print(json.dumps(crawl(sys.argv[1], sys.argv[2], max_pages=int(sys.argv[4]))))
