// demcal serve: keep the campaign page's live part fresh (polling; no build step).
(function () {
  "use strict";
  const box = document.getElementById("livebox");
  const poll = document.getElementById("poll");
  if (!box) return;
  const src = box.dataset.src;
  let last = box.innerHTML;
  async function tick() {
    let state = "unknown";
    try {
      const r = await fetch(src, {cache: "no-store"});
      if (r.ok) {
        const html = await r.text();
        if (html !== last) { box.innerHTML = html; last = html; }
        const live = document.getElementById("live");
        state = live ? live.dataset.state : "unknown";
        poll.textContent = "live: read " + new Date().toLocaleTimeString() +
          (state === "running" ? " (every 2 s)" : " (every 10 s: not running)");
      } else {
        poll.textContent = "live: the server answered " + r.status;
      }
    } catch (e) {
      poll.textContent = "live: the server is not reachable (stopped?)";
    }
    setTimeout(tick, state === "running" ? 2000 : 10000);
  }
  const first = document.getElementById("live");
  setTimeout(tick, first && first.dataset.state === "running" ? 2000 : 10000);
})();
