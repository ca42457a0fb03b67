"""Open the HTML report (``snakemake --report``) in a real browser, headless Chromium from the
distribution's packages, and check that what it shows renders: each result category opened
from the menu, its entries listed, every table's rows and every figure's image drawn. A
screenshot per category goes beside it. ``make report`` runs it.

Chromium is driven over its DevTools protocol on a pipe (``--remote-debugging-pipe``: JSON
messages on file descriptors 3 and 4, each ended by a NUL byte), so nothing beyond the browser
is needed.

    python -m yodo.report.browser results/report.html --out results/report_check
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from yodo.errors import YodoError

CATEGORIES = ("Tables I-III", "Fig. 5", "Ablations", "Running time")


class Browser:
    def __init__(self, binary: str):
        to_chrome_r, self._to_chrome = os.pipe()
        self._from_chrome, from_chrome_w = os.pipe()

        def child_fds():  # Chromium reads commands from fd 3 and writes replies to fd 4
            import fcntl

            r, w = (fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (to_chrome_r, from_chrome_w))
            os.dup2(r, 3)
            os.dup2(w, 4)

        self.proc = subprocess.Popen(
            [binary, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
             "--window-size=1400,1000", "--remote-debugging-pipe", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            pass_fds=(3, 4), preexec_fn=child_fds)
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._id, self._buf, self.session = 0, b"", None

    def send(self, method: str, timeout_s: float = 30.0, **params) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if self.session and not method.startswith("Target."):
            msg["sessionId"] = self.session
        os.write(self._to_chrome, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout_s
        while True:
            while b"\0" in self._buf:
                raw, self._buf = self._buf.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._id:
                    if "error" in reply:
                        raise YodoError(f"Chromium: {method}: {reply['error'].get('message')}")
                    return reply.get("result", {})
            if time.monotonic() > deadline:
                raise YodoError(f"Chromium did not answer {method} within {timeout_s:.0f} s")
            chunk = os.read(self._from_chrome, 1 << 20)
            if not chunk:
                raise YodoError("Chromium exited")
            self._buf += chunk

    def open(self, url: str) -> None:
        target = self.send("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.send("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        self.send("Page.enable")
        self.send("Page.navigate", url=url)

    def js(self, expr: str):
        r = self.send("Runtime.evaluate", expression=expr, returnByValue=True, awaitPromise=True)
        return r.get("result", {}).get("value")

    def wait_for(self, expr: str, timeout_s: float = 20.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            value = self.js(expr)
            if value:
                return value
            time.sleep(0.25)
        return None

    def screenshot(self, path: Path) -> None:
        data = self.send("Page.captureScreenshot", format="png")["data"]
        path.write_bytes(base64.b64decode(data))

    def close(self) -> None:
        try:
            self.send("Browser.close", timeout_s=5)
        except YodoError:
            pass
        self.proc.kill()
        self.proc.wait()


def _click(text: str, click: bool = True) -> str:
    """JS: (click) the innermost element whose own text is ``text``; true if one was found."""
    return (f"(() => {{ const want = {json.dumps(text)}; const els = [...document.querySelectorAll('body *')]"
            ".filter(e => e.childElementCount === 0 && e.textContent.trim() === want);"
            f" if (!els.length) return false; {'els[0].click(); ' if click else ''}return true; }})()")


# The rows of the open category's list that the report can show (an eye button each).
ENTRIES = "[...document.querySelectorAll('tbody tr')].filter(r => r.querySelector('a[iconname=eye]'))"
ROWS = f"{ENTRIES}.map(r => [...r.querySelectorAll('td')].map(td => td.innerText.trim()).filter(t => t).join(' '))"
SHOWN = ("(() => { const f = document.querySelector('iframe'); const imgs = [...document.querySelectorAll('img')]"
         ".filter(i => i.complete && i.naturalWidth > 100);"
         " return {iframe: f ? (f.src || '') : '', images: imgs.map(i => [i.naturalWidth, i.naturalHeight])}; })()")


def _view(i: int) -> str:
    return f"(() => {{ {ENTRIES}[{i}].querySelector('a[iconname=eye]').click(); return true; }})()"


def _shown(b: Browser, before: dict) -> dict:
    """What the main panel shows after an entry's eye was clicked (``before``: what it showed
    until then): an HTML table's rows, or an image's size."""
    for _ in range(20):
        seen = b.js(SHOWN) or {}
        if seen != before and seen.get("iframe", "").startswith("data:text/html"):
            page = base64.b64decode(seen["iframe"].split("base64,", 1)[1]).decode()
            return dict(shown=True, kind="table", table_rows=page.count("<tr"))
        if seen != before and seen.get("images"):
            w, h = seen["images"][-1]
            return dict(shown=True, kind="figure", image_px=[w, h])
        time.sleep(0.25)
    return dict(shown=False)


def check(report: Path, out: Path, binary: str | None = None) -> dict:
    """Per category and entry (an HTML table or a PNG figure): whether the report showed it, and
    its table rows or image size; a screenshot of each in ``out``."""
    binary = binary or shutil.which("chromium") or shutil.which("chromium-browser")
    if binary is None:
        raise YodoError("no Chromium found: install Debian's package (apt-get install chromium)")
    if not report.is_file():
        raise YodoError(f"no report {report}: run snakemake --report {report}")
    out.mkdir(parents=True, exist_ok=True)
    b = Browser(binary)
    found = {}
    try:
        b.open(report.resolve().as_uri())
        if not b.wait_for(_click(CATEGORIES[0], click=False)):
            raise YodoError(f"the report {report} shows no {CATEGORIES[0]!r} in its menu")
        b.screenshot(out / "home.png")
        for category in CATEGORIES:
            if not b.wait_for(_click(category), timeout_s=10):
                found[category] = dict(missing=True)
                continue
            rows = b.wait_for(ROWS, timeout_s=10) or []
            entries = {}
            for i, label in enumerate(rows):
                if label.endswith(("csv", "tex", "svg")):  # downloads, not shown in the page
                    continue
                before = b.js(SHOWN) or {}
                b.js(_view(i))
                entries[label] = _shown(b, before)
                b.screenshot(out / (f"{category} {label}".replace(" ", "_").replace(".", "") + ".png"))
            found[category] = entries
            b.js(_click("Results"))  # the breadcrumb: back to the categories
    finally:
        b.close()
    return found


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("report", type=Path)
    p.add_argument("--out", type=Path, default=Path("results/report_check"))
    args = p.parse_args(argv)
    try:
        found = check(args.report, args.out)
    except YodoError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(json.dumps(found, indent=1))
    bad = [f"{c}: {e}" for c, entries in found.items() for e, v in
           (entries.items() if "missing" not in entries else [("(category)", {"shown": False})])
           if not v.get("shown")]
    if bad or not any(found.values()):
        print("error: not shown: " + ("; ".join(bad) or "no entries"), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
