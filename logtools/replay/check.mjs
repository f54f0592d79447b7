// Opens a replay HTML file in a real headless browser (Debian's chromium, driven by playwright-core) and
// reports what a person would see, as JSON on stdout; tests/logtools/test_replay.py judges it.
//   node check.mjs REPLAY.html OUT_DIR [CHROMIUM]
// Records every console message and page error, every request other than the file itself (there must be
// none: the page is self-contained), then screenshots the 3D view at the slider's start and after moving
// the slider (OUT_DIR/view_start.png, view_moved.png) and the whole page (OUT_DIR/page.png).
import { chromium } from "playwright-core";
import { pathToFileURL } from "node:url";
import path from "node:path";

const [html, out, exe = process.env.FFM_CHROMIUM || "/usr/bin/chromium"] = process.argv.slice(2);
if (!html || !out) {
  console.error("usage: node check.mjs REPLAY.html OUT_DIR [CHROMIUM]");
  process.exit(2);
}
const url = pathToFileURL(path.resolve(html)).href;
// SwiftShader: WebGL in software, there is no GPU here (and none in CI)
const browser = await chromium.launch({ executablePath: exe, headless: true,
  args: ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"] });
const report = { console: [], pageErrors: [], requests: [], failedRequests: [] };
try {
  const page = await browser.newPage({ viewport: { width: 1100, height: 820 } });
  page.on("console", (m) => report.console.push({ type: m.type(), text: m.text() }));
  page.on("pageerror", (e) => report.pageErrors.push(String(e)));
  page.on("request", (r) => { if (r.url() !== url) report.requests.push(r.url()); });
  page.on("requestfailed", (r) => report.failedRequests.push(r.url()));
  await page.goto(url, { waitUntil: "load" });
  await page.waitForSelector("body[data-ready='1']", { timeout: 60000 });
  report.frames = await page.evaluate(() => window.ffmReplay.frames);
  report.title = await page.locator("#title").textContent();
  report.documentTitle = await page.title();
  report.scripts = await page.evaluate(() => document.scripts.length);
  report.images = await page.evaluate(() => document.images.length);
  const view = page.locator("#view canvas");
  await view.screenshot({ path: path.join(out, "view_start.png") });
  report.frameStart = await page.evaluate(() => window.ffmReplay.frame);
  const target = Math.floor(report.frames * Number(process.env.FFM_REPLAY_AT || 0.6));   // the slider's second position
  await page.locator("#slider").fill(String(target));
  report.frameMoved = await page.evaluate(() => window.ffmReplay.frame);
  report.timeLabel = await page.locator("#time").textContent();
  await view.screenshot({ path: path.join(out, "view_moved.png") });
  // play for a moment at 10x: the frame must move on by itself
  await page.locator("#slider").fill("0");
  await page.selectOption("#speed", "10");
  await page.locator("#play").click();
  await page.waitForFunction(() => window.ffmReplay.frame > 0, null, { timeout: 60000 });
  await page.locator("#play").click();
  report.framePlayed = await page.evaluate(() => window.ffmReplay.frame);
  await page.locator("#slider").fill(String(target));
  await page.screenshot({ path: path.join(out, "page.png") });
} finally {
  await browser.close();
}
console.log(JSON.stringify(report));
