"""Cap the console page's frame rate (issue 11: the browser's frame rate shares the CPU with the
control loop).

viser renders on demand, but each scene update opens a 250 ms window of continuous frames: at
20 scene updates/s a page never leaves it and renders at the display's 60 Hz, three frames per
update, each a full software-WebGL render on a machine without a GPU. :func:`script` wraps the
page's ``requestAnimationFrame`` so that frames come at most ``fps`` times a second (every
callback of a frame still runs, later); :func:`inject` puts it in the page's ``<head>`` before
viser's own scripts load. The scene's update rate is unchanged.
"""

from __future__ import annotations

import gzip

MAX_FPS = 20.0           # = the console's scene rate: one render per scene update


def script(fps: float = MAX_FPS) -> str:
    """The inline script (a ``<script>`` element) capping requestAnimationFrame at ``fps``."""
    if not 1.0 <= fps <= 240.0:
        raise ValueError(f"fps must be in [1, 240]; got {fps!r}")
    return ("<script>(function(){var min=" + f"{1000.0 / fps:.3f}" + ","
            "raf=window.requestAnimationFrame.bind(window),last=-1e9,queue=[],armed=false,n=0;"
            "function run(t){if(t-last<min-1){setTimeout(function(){raf(run)},min-(t-last)-1);"
            "return}last=t;armed=false;var q=queue;queue=[];for(var i=0;i<q.length;i++){"
            "try{q[i][1](t)}catch(e){setTimeout(function(){throw e})}}}"
            "window.requestAnimationFrame=function(cb){n+=1;queue.push([n,cb]);"
            "if(!armed){armed=true;raf(run)}return n};"
            "window.cancelAnimationFrame=function(id){queue=queue.filter(function(e){"
            "return e[0]!==id})};window.__tandemMaxFps=" + f"{fps:g}" + "})();</script>")


def inject(body: bytes, tag: str, gzipped: bool = False) -> bytes:
    """``body`` (an HTML page, gzip-compressed if ``gzipped``) with ``tag`` right after
    ``<head>`` (unchanged if it has none)."""
    html = gzip.decompress(body) if gzipped else body
    head = html.find(b"<head>")
    if head < 0:
        return body
    at = head + len(b"<head>")
    html = html[:at] + tag.encode() + html[at:]
    return gzip.compress(html) if gzipped else html
