"""Driving the console's page in headless Chromium, shared by the browser tests: the launch
flags, the page's labelled inputs (Viser's slider and number rows), and module fixtures — a
:class:`~server.console.Console` for the requesting module's ``pair`` fixture (a
:class:`console_harness.FakePair` named ``tc``), one browser and one page on it (imported into a
test module, each fixture is that module's own)."""

from __future__ import annotations

import re

import pytest

from server.console import Console
from server.net import transport

CHROMIUM_ARGS = ["--no-sandbox", "--headless=new", "--disable-gpu",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]


def field(page, label: str):
    """The text input of the slider/number row labelled ``label`` (exact text)."""
    lab = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$")).first
    fid = lab.get_attribute("for")
    return page.locator(f"xpath=//label[@for='{fid}']/ancestor::div[3]").locator(
        "input[type=text]").first


def in_control(page) -> None:
    """``page`` holds control: taken if it does not (a test run alone, no earlier one took it)."""
    if not page.get_by_text("In control").is_visible():
        page.get_by_role("button", name="Take control").click()
    page.get_by_text("In control").wait_for(timeout=5000)


def text_field(page, label: str):
    """The text input labelled ``label`` (exact text)."""
    lab = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$")).first
    fid = lab.get_attribute("for")
    return page.locator(f"xpath=//label[@for='{fid}']/ancestor::div[3]").locator("input").first


@pytest.fixture(scope="module")
def console(pair):
    with transport.Node("tc", "console-test", transport.default_config(
            connect=pair.endpoint)) as node:
        c = Console(node, "tc", port=0)
        try:
            c.start()
            yield c
        finally:
            c.close()


@pytest.fixture(scope="module")
def browser(chromium):
    from playwright.sync_api import sync_playwright
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="module")
def page(browser, console):
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    try:
        pg = context.new_page()
        pg.goto(console.url)
        pg.get_by_role("button", name="Take control").wait_for(timeout=30000)
        yield pg
    finally:
        context.close()
