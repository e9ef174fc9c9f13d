// demcal serve, /photos: choose photos, drag a region of interest on each, measure through
// POST /api/aor (the same code and JSON as `demcal aor image --json`). Plain JavaScript.
(function () {
  "use strict";
  const $ = (id) => document.getElementById(id);
  const photos = [];          // {file, url, w, h, roi: [x0, y0, x1, y1] | null}
  let sel = -1;
  let lastJSON = null;
  const img = $("photo"), canvas = $("overlay"), ctx = canvas.getContext("2d");

  function fmt(v, nd) { return (v === null || v === undefined) ? "—" : Number(v).toFixed(nd); }
  function esc(s) {
    return String(s).replace(/[&<>"']/g, (c) => ({"&": "&amp;", "<": "&lt;", ">": "&gt;",
      '"': "&quot;", "'": "&#39;"}[c]));
  }

  function addFiles(list) {
    let skipped = 0;
    for (const f of list) {
      if (photos.length >= 20) { skipped++; continue; }
      photos.push({file: f, url: URL.createObjectURL(f), w: 0, h: 0, roi: null});
    }
    if (skipped) {
      $("status").textContent = skipped + " photo(s) left out: at most 20 in one measurement";
      $("status").className = "err";
    }
    renderThumbs();
    if (sel < 0 && photos.length) select(0);
    $("measure").disabled = photos.length === 0;
  }

  function renderThumbs() {
    const t = $("thumbs");
    t.innerHTML = "";
    photos.forEach((p, i) => {
      const im = document.createElement("img");
      im.src = p.url; im.title = p.file.name; im.className = i === sel ? "sel" : "";
      im.addEventListener("click", () => select(i));
      t.appendChild(im);
    });
  }

  function select(i) {
    sel = i;
    img.onload = () => {
      photos[i].w = img.naturalWidth; photos[i].h = img.naturalHeight;
      canvas.width = img.clientWidth; canvas.height = img.clientHeight;
      draw();
      img.dataset.ready = "1";
    };
    img.onerror = () => {   // e.g. a TIFF: the server reads it, this browser cannot show it
      canvas.width = 0; canvas.height = 0;
      $("status").textContent = photos[i].file.name + ": this browser cannot show the photo; " +
        "it can still be measured (whole, or with a ROI typed into the CLI)";
      $("status").className = "muted";
    };
    img.dataset.ready = "0";
    img.src = photos[i].url;
    renderThumbs();
    showRoi();
  }

  function scale() {   // photo pixels per displayed pixel
    return img.naturalWidth / img.clientWidth;
  }

  function draw(live) {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    const r = live || (sel >= 0 && photos[sel].roi ? photos[sel].roi.map((v) => v / scale()) : null);
    if (!r) return;
    ctx.fillStyle = "rgba(31,111,235,0.12)";
    ctx.strokeStyle = "#1f6feb"; ctx.lineWidth = 2;
    ctx.fillRect(r[0], r[1], r[2] - r[0], r[3] - r[1]);
    ctx.strokeRect(r[0], r[1], r[2] - r[0], r[3] - r[1]);
  }

  function showRoi() {
    const p = photos[sel];
    $("roi").textContent = p && p.roi ? p.roi.join(",") : "none (drag on the photo)";
  }

  let start = null;
  function pos(ev) {
    const b = canvas.getBoundingClientRect();
    return [Math.min(Math.max(ev.clientX - b.left, 0), b.width),
            Math.min(Math.max(ev.clientY - b.top, 0), b.height)];
  }
  canvas.addEventListener("mousedown", (ev) => { if (sel >= 0) { start = pos(ev); ev.preventDefault(); } });
  window.addEventListener("mousemove", (ev) => {
    if (!start) return;
    const q = pos(ev);
    draw([Math.min(start[0], q[0]), Math.min(start[1], q[1]), Math.max(start[0], q[0]),
          Math.max(start[1], q[1])]);
  });
  window.addEventListener("mouseup", (ev) => {
    if (!start) return;
    const q = pos(ev), s = scale(), p = photos[sel];
    const x0 = Math.round(Math.min(start[0], q[0]) * s), x1 = Math.round(Math.max(start[0], q[0]) * s);
    const y0 = Math.round(Math.min(start[1], q[1]) * s), y1 = Math.round(Math.max(start[1], q[1]) * s);
    start = null;
    if (x1 - x0 < 2 || y1 - y0 < 2) { draw(); return; }       // a click, not a drag
    p.roi = [Math.max(0, x0), Math.max(0, y0), Math.min(p.w, x1), Math.min(p.h, y1)];
    draw(); showRoi();
  });
  window.addEventListener("resize", () => {
    if (sel >= 0) { canvas.width = img.clientWidth; canvas.height = img.clientHeight; draw(); }
  });

  $("files").addEventListener("change", (ev) => addFiles(ev.target.files));
  const drop = $("drop");
  drop.addEventListener("dragover", (ev) => { ev.preventDefault(); drop.classList.add("over"); });
  drop.addEventListener("dragleave", () => drop.classList.remove("over"));
  drop.addEventListener("drop", (ev) => {
    ev.preventDefault(); drop.classList.remove("over"); addFiles(ev.dataTransfer.files);
  });
  $("clearroi").addEventListener("click", () => {
    if (sel >= 0) { photos[sel].roi = null; draw(); showRoi(); }
  });

  function form() {
    const fd = new FormData();
    photos.forEach((p) => fd.append("photos", p.file, p.file.name));
    const rois = photos.map((p) => p.roi ? p.roi.join(",") : null);
    const same = rois.every((r) => r === rois[0]);
    if (same) { if (rois[0]) fd.append("roi", rois[0]); }
    else photos.forEach((p, i) => fd.append("roi", rois[i] || [0, 0, p.w, p.h].join(",")));
    fd.append($("scalekind").value, $("scale").value);
    fd.append("flank", $("flank").value);
    fd.append("heap", $("heap").value);
    fd.append("segmentation", $("segmentation").value);
    if ($("perflank").checked) fd.append("per-flank", "1");
    if ($("force") && $("force").checked) fd.append("force", "1");
    fd.append("plot", "1");
    return fd;
  }

  $("measure").addEventListener("click", async () => {
    $("status").textContent = "measuring…";
    $("status").className = "muted";
    $("measure").disabled = true;
    try {
      const r = await fetch("/api/aor", {method: "POST", body: form()});
      const j = await r.json();
      const plot = j.plot_png; delete j.plot_png;
      lastJSON = j;
      $("download").disabled = false;
      if (plot) { $("fitplot").src = plot; $("fitplot").hidden = false; }
      else $("fitplot").hidden = true;
      if (!r.ok) {
        $("status").textContent = "error (" + r.status + "): " + (j.error || "");
        $("status").className = "err";
      } else {
        $("status").textContent = "measured " + j.n + " of " + j.photos.length;
      }
      renderResults(j);
    } catch (e) {
      $("status").textContent = "error: " + e; $("status").className = "err";
    } finally {
      $("measure").disabled = photos.length === 0;
    }
  });

  function renderResults(j) {
    if (!j.photos) { $("results").innerHTML = ""; return; }
    let h = "<table id=restable><tr><th class=l>photo</th><th>AoR °</th><th>left °</th>" +
      "<th>right °</th><th>R²</th><th>tilt °</th><th>mm/px</th><th class=l>flank</th>" +
      "<th class=l>ROI</th><th class=l>warnings / error</th></tr>";
    j.photos.forEach((p, i) => {
      const note = p.error ? "<span class=err>" + esc(p.error) + "</span>"
        : esc((p.warnings || []).join("; "));
      h += "<tr><td class=l>" + esc(p.path) + "</td><td id=angle-" + i + " data-value='" +
        (p.angle_deg === null ? "" : p.angle_deg) + "'>" + fmt(p.angle_deg, 2) + "</td><td>" +
        fmt(p.left_deg, 2) + "</td><td>" + fmt(p.right_deg, 2) + "</td><td>" +
        fmt(p.r_squared, 4) + "</td><td>" + fmt(p.tilt_deg, 2) + "</td><td>" +
        fmt(p.mm_per_px, 4) + "</td><td class=l>" + esc(p.flank || "") + "</td><td class=l>" +
        esc(p.roi ? p.roi.join(",") : "") + "</td><td class=l>" + note + "</td></tr>";
    });
    h += "</table>";
    if (j.mean_deg !== null && j.mean_deg !== undefined) {
      h += "<p><b>AoR</b> <span id=mean data-value='" + j.mean_deg + "'>" + fmt(j.mean_deg, 2) +
        "°</span>" + (j.sd_deg !== null ? " ± <span id=sd data-value='" + j.sd_deg + "'>" +
        fmt(j.sd_deg, 2) + "°</span> (sd)" : "") + " · n = " + j.n + "</p>";
    }
    $("results").innerHTML = h;
  }

  $("download").addEventListener("click", () => {
    if (!lastJSON) return;
    const blob = new Blob([JSON.stringify(lastJSON, null, 2)], {type: "application/json"});
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob); a.download = "aor.json";
    document.body.appendChild(a); a.click(); a.remove();
  });
})();
