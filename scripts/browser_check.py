"""Opens our HTML pages in a real headless Chromium (Playwright driving Debian's
/usr/bin/chromium) and fails on what a user would see go wrong:

- any console error or uncaught page error, or a request that fails;
- a figure (an outermost <svg>, a <canvas> or an <img>) with zero width or height;
- on an episode viewer (a page with #slider): moving the slider from the keyboard must move the
  robot, update the step text, and draw non-blank local-map canvases; a soft actor-critic's
  viewer must draw its action distribution's samples.

Usage: python scripts/browser_check.py --shots DIR PAGE.html [PAGE.html ...]
A screenshot of each page is written to DIR (to look at, not compared).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from playwright.sync_api import sync_playwright


def check(page, path: Path, shots: Path) -> list[str]:
    problems: list[str] = []
    page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url}"))
    page.goto(path.resolve().as_uri(), wait_until="load")
    figures = page.eval_on_selector_all(
        "svg:not(svg svg), canvas, img",
        "els => els.map(e => { const r = e.getBoundingClientRect();"
        " return [e.tagName.toLowerCase(), e.id || '', r.width, r.height]; })",
    )
    if not figures:
        problems.append("no figure (svg, canvas or img) on the page")
    for tag, ident, w, h in figures:
        if not (w > 0 and h > 0):
            problems.append(f"<{tag} id='{ident}'> has size {w} x {h}")
    if page.query_selector("#slider"):
        before = page.eval_on_selector("#robot", "e => [e.getAttribute('cx'), e.getAttribute('cy')]")
        text0 = page.inner_text("#stepinfo")
        page.focus("#slider")
        page.keyboard.press("End")
        page.wait_for_timeout(300)
        after = page.eval_on_selector("#robot", "e => [e.getAttribute('cx'), e.getAttribute('cy')]")
        text1 = page.inner_text("#stepinfo")
        if before == after:
            problems.append(f"the slider did not move the robot (still at {before})")
        if text0 == text1:
            problems.append(f"the slider did not change the step text ({text0!r})")
        lit = page.eval_on_selector_all(
            "canvas.map",
            "cs => cs.map(c => { const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;"
            " let n = 0; for (let i = 0; i < d.length; i += 4) if (d[i] > 0) n++; return n; })",
        )
        if not lit or max(lit) == 0:
            problems.append(f"the local-map canvases are blank ({lit})")
        print(f"  slider: robot {before} -> {after}; {text0!r} -> {text1!r}; lit map cells {lit}")
        # A soft actor-critic's viewer draws its action distribution (samples, mean, command).
        if "Action distribution" in page.inner_text("#qtitle"):
            page.keyboard.press("Home")
            page.wait_for_timeout(300)
            dots = page.eval_on_selector_all("#q g circle", "cs => cs.length")
            if dots < 10:
                problems.append(f"the action distribution shows {dots} points, expected its samples")
            print(f"  action distribution: {dots} points at step 0")
        # The screenshot shows the middle of the episode.
        page.eval_on_selector("#slider", "e => { e.value = Math.floor(e.max / 2); e.dispatchEvent(new Event('input')); }")
        page.wait_for_timeout(300)
    shot = shots / (path.stem + ".png")
    page.screenshot(path=str(shot), full_page=True)
    print(f"  {len(figures)} figures, screenshot {shot}")
    return problems


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shots", type=Path, required=True)
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    ap.add_argument("pages", type=Path, nargs="+")
    args = ap.parse_args()
    args.shots.mkdir(parents=True, exist_ok=True)
    failed = 0
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=args.chromium, args=["--no-sandbox"])
        for path in args.pages:
            print(f"{path}:")
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            problems = check(page, path, args.shots)
            page.close()
            for pr in problems:
                print(f"  FAIL {pr}")
            failed += bool(problems)
        browser.close()
    print(f"{len(args.pages) - failed} of {len(args.pages)} pages passed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
