// Opens an MCAP log (or a live Foxglove WebSocket server) in the open-source Foxglove Studio
// web build (@foxglove/studio-base 1.48.0), served from this machine, in headless Chromium;
// reports the data source's problems and saves screenshots.
//
//   node check.mjs --modules DIR/node_modules --log FILE.mcap --layout LAYOUT.json
//                  --out DIR [--time RFC3339] [--wait SECONDS] [--chromium /usr/bin/chromium]
//   node check.mjs ... --ws ws://127.0.0.1:8765 --shots 2 --interval 5
//
// The page (index.html) boots Studio with the layout as id "swarm" and the deep link
// ?ds=remote-file&ds.url=... (or ds=foxglove-websocket), served here with Range requests.
// Problems are read twice: from the Data source sidebar's Problems tab (the list Studio shows
// a user) and from the console, where the player logs each one ("Player problem ...").
// Prints one JSON line: {"problems": [...], "console_problems": [...], "screenshots": [...]}.
// Exit 0 when the page booted, the source loaded and there are no problems; 1 otherwise.
import { createReadStream, readFileSync, statSync } from "node:fs";
import http from "node:http";
import { createRequire } from "node:module";
import path from "node:path";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));

function parseArgs(argv) {
  const out = { chromium: "/usr/bin/chromium", shots: 1, interval: 3, timeout: 120, wait: 8 };
  for (let i = 0; i < argv.length; i += 2) {
    const key = argv[i].replace(/^--/, "");
    out[key] = argv[i + 1];
  }
  for (const k of ["shots", "interval", "timeout", "wait"]) out[k] = Number(out[k]);
  if (!out.modules || !out.out || (!out.log && !out.ws)) {
    throw new Error("usage: check.mjs --modules DIR --out DIR (--log FILE | --ws URL) [--layout FILE]");
  }
  return out;
}

const TYPES = {
  ".html": "text/html", ".js": "application/javascript", ".json": "application/json",
  ".wasm": "application/wasm", ".png": "image/png", ".ttf": "font/ttf",
};

/** Serves the page, the Studio bundle, React, the layout and the log (with Range requests). */
function serve(args) {
  const studio = path.join(args.modules, "@foxglove/studio-base/assets");
  const files = {
    "/index.html": path.join(here, "index.html"),
    "/vendor/react.production.min.js": path.join(args.modules, "react/umd/react.production.min.js"),
    "/vendor/react-dom.production.min.js":
      path.join(args.modules, "react-dom/umd/react-dom.production.min.js"),
  };
  if (args.layout) files["/layout.json"] = args.layout;
  if (args.log) files["/log.mcap"] = args.log;
  const server = http.createServer((req, res) => {
    const url = new URL(req.url, "http://localhost");
    if (url.pathname === "/favicon.ico") {
      res.writeHead(204).end();
      return;
    }
    let file = files[url.pathname];
    if (!file && url.pathname.startsWith("/studio/")) {
      const rel = path.normalize(url.pathname.slice("/studio/".length));
      if (!rel.startsWith("..")) file = path.join(studio, rel);
    }
    let size;
    try {
      size = statSync(file).size;
    } catch {
      res.writeHead(404).end();
      return;
    }
    const headers = {
      "Content-Type": TYPES[path.extname(file)] ?? "application/octet-stream",
      "Accept-Ranges": "bytes",
      "Access-Control-Allow-Origin": "*",
      "Cache-Control": "no-store",
    };
    const range = /^bytes=(\d*)-(\d*)$/.exec(req.headers.range ?? "");
    if (range) {
      let start = range[1] === "" ? size - Number(range[2]) : Number(range[1]);
      let end = range[1] === "" || range[2] === "" ? size - 1 : Number(range[2]);
      start = Math.max(0, start);
      end = Math.min(end, size - 1);
      if (start > end) {
        res.writeHead(416, { "Content-Range": `bytes */${size}` }).end();
        return;
      }
      res.writeHead(206, {
        ...headers, "Content-Range": `bytes ${start}-${end}/${size}`,
        "Content-Length": end - start + 1,
      });
      if (req.method === "HEAD") res.end();
      else createReadStream(file, { start, end }).pipe(res);
      return;
    }
    res.writeHead(200, { ...headers, "Content-Length": size });
    if (req.method === "HEAD") res.end();
    else createReadStream(file).pipe(res);
  });
  return new Promise((resolve) => server.listen(0, "127.0.0.1", () => resolve(server)));
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function waitFor(page, fn, timeoutMs, what) {
  const until = Date.now() + timeoutMs;
  for (;;) {
    const value = await page.evaluate(fn);
    if (value) return value;
    if (Date.now() > until) throw new Error(`timed out waiting for ${what}`);
    await sleep(250);
  }
}

/** The data source's problems, as the Data source sidebar's Problems tab lists them. */
async function readProblems(page) {
  const source = page.locator('button[data-sidebar-key="connection"]');
  if ((await source.getAttribute("aria-selected")) !== "true") await source.click();
  await page.getByRole("tab", { name: /^Problems/ }).first().click({ timeout: 15000 });
  await sleep(500);
  return page.evaluate(() => {
    const tab = [...document.querySelectorAll('[role="tab"]')].find(
      (el) => el.textContent.startsWith("Problems"));
    const none = [...document.querySelectorAll("p, span, div")].some(
      (el) => el.children.length === 0 && el.textContent === "No problems found");
    const items = [...document.querySelectorAll("li .MuiListItemText-primary")]
      .map((el) => el.textContent);
    if (none && tab?.textContent === "Problems" && items.length === 0) return [];
    return items.length > 0 ? items : [`unreadable problems tab: ${tab?.textContent}`];
  });
}

async function main() {
  const args = parseArgs(process.argv.slice(2));
  const require = createRequire(path.join(args.modules, "noop.js"));
  const { chromium } = require("playwright-core");
  const server = await serve(args);
  const base = `http://127.0.0.1:${server.address().port}`;
  const q = new URLSearchParams();
  if (args.layout) {
    q.set("layout", "/layout.json");
    q.set("layoutId", "swarm");
  }
  if (args.log) {
    q.set("ds", "remote-file");
    q.set("ds.url", `${base}/log.mcap`);
  } else {
    q.set("ds", "foxglove-websocket");
    q.set("ds.url", args.ws);
  }
  if (args.time) q.set("time", args.time);
  const browser = await chromium.launch({
    executablePath: args.chromium,
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
      "--enable-unsafe-swiftshader", "--disable-background-networking",
      "--disable-component-update", "--disable-sync", "--no-first-run"],
  });
  const result = { url: `${base}/index.html?${q}`, problems: null, console_problems: [],
    screenshots: [], console_errors: [], page_errors: [] };
  let page;
  try {
    page = await browser.newPage({ viewport: { width: 1600, height: 1000 } });
    page.on("console", (m) => {
      const text = m.text();
      // The player logs every problem it reports as "Player problem <id> {...}".
      if (/Player problem/.test(text)) result.console_problems.push(text.slice(0, 500));
      else if (m.type() === "error") result.console_errors.push(text.slice(0, 500));
    });
    page.on("pageerror", (e) => result.page_errors.push(String(e).slice(0, 500)));
    await page.goto(result.url, { timeout: args.timeout * 1000 });
    await waitFor(page, () => window.__studioBooted || window.__studioBootError,
      args.timeout * 1000, "the app to boot");
    const bootError = await page.evaluate(() => window.__studioBootError);
    if (bootError) throw new Error(`boot: ${bootError}`);
    // Let the source load and the panels draw (the plots preload the whole log in blocks).
    await sleep(args.wait * 1000);
    result.problems = await readProblems(page);
    // Close the sidebar again (the screenshots show the panels) and the 3D panel's hint.
    await page.locator('button[data-sidebar-key="connection"]').click();
    await page.getByText("Open settings to configure topics and layers.").locator("..")
      .locator("button").first().click({ timeout: 2000 }).catch(() => {});
    await sleep(1000);
    for (let k = 0; k < args.shots; k++) {
      if (k > 0) await sleep(args.interval * 1000);
      const shot = path.join(args.out, `foxglove_${k}.png`);
      await page.screenshot({ path: shot });
      result.screenshots.push(shot);
    }
    result.body = (await page.evaluate(() => document.body.innerText)).slice(0, 4000);
  } catch (err) {
    result.error = String(err && err.stack || err);
    if (page) {
      const shot = path.join(args.out, "foxglove_error.png");
      await page.screenshot({ path: shot }).catch(() => {});
      result.screenshots.push(shot);
      result.body = (await page.evaluate(() => document.body.innerText).catch(() => ""))
        .slice(0, 4000);
    }
  } finally {
    await browser.close();
    server.close();
  }
  console.log(JSON.stringify(result));
  const clean = !result.error && Array.isArray(result.problems) && result.problems.length === 0
    && result.console_problems.length === 0;
  process.exit(clean ? 0 : 1);
}

main().catch((err) => { console.error(err); process.exit(2); });
