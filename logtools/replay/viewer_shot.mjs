// Screenshots the Rerun web viewer (served by `rerun --serve-web` on 127.0.0.1, inside the private network
// namespace python -m ffm.logtools.viewer_shot sets up) in Debian's chromium, headless, WebGL by SwiftShader,
// driven by playwright-core. Prints a JSON report (console messages, page errors, requests that failed) on
// stdout; ffm.logtools.viewer_shot judges it.
//   node viewer_shot.mjs URL OUT.png [WIDTHxHEIGHT] [TIMEOUT_S] [CLICK_X_FRACTION]
// The viewer is one canvas with no DOM to wait on: the page is screenshotted every 3 s until two shots in a
// row are identical (the data is loaded and drawn) or TIMEOUT_S passes. CLICK_X_FRACTION, when given, drags
// the time panel's ruler at that fraction of the page width first (to move the time cursor).
import { chromium } from "playwright-core";
import fs from "node:fs";

const [url, out, size = "1400x860", timeoutS = "120", clickX = ""] = process.argv.slice(2);
if (!url || !out) {
  console.error("usage: node viewer_shot.mjs URL OUT.png [WIDTHxHEIGHT] [TIMEOUT_S] [CLICK_X_FRACTION]");
  process.exit(2);
}
const [width, height] = size.split("x").map(Number);
const exe = process.env.FFM_CHROMIUM || "/usr/bin/chromium";
const browser = await chromium.launch({ executablePath: exe, headless: true,
  args: ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"] });
const report = { console: [], pageErrors: [], failedRequests: [], shots: 0, settled: false };
try {
  const page = await browser.newPage({ viewport: { width, height } });
  page.on("console", (m) => {
    if (m.type() === "error" || m.type() === "warning") report.console.push({ type: m.type(), text: m.text() });
  });
  page.on("pageerror", (e) => report.pageErrors.push(String(e)));
  page.on("requestfailed", (r) => report.failedRequests.push(r.url()));
  await page.goto(url, { waitUntil: "load" });
  const deadline = Date.now() + Number(timeoutS) * 1000;
  let prev = null;
  // the drag is done twice, each after the view has settled: a viewer still streaming the recording in
  // follows it to its end and can undo the first one
  let drags = clickX === "" ? 0 : 2;
  while (Date.now() < deadline) {
    await page.waitForTimeout(3000);
    const png = await page.screenshot();
    report.shots += 1;
    if (prev !== null && png.equals(prev)) {
      if (drags === 0) { report.settled = true; break; }
      // a short drag on the time ruler (the row of time labels at the time panel's top) moves the cursor
      const x = Math.round(width * Number(clickX)), y = height - Number(process.env.FFM_RULER_DY || 108);
      await page.mouse.move(x, y);
      await page.mouse.down();
      await page.mouse.move(x + 3, y, { steps: 3 });
      await page.mouse.up();
      await page.mouse.move(width - 5, Math.round(height / 2));   // off the ruler: no hover tooltip in the shot
      drags -= 1;
      prev = null;
      continue;
    }
    prev = png;
  }
  fs.writeFileSync(out, await page.screenshot());
} finally {
  await browser.close();
}
console.log(JSON.stringify(report));
