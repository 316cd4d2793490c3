/* texval's image viewer (texval/reports/viewer.py writes its data; docs/reports.md tells users how to drive it).
 * Plain JavaScript, no dependency, inlined in report.html: it works opened from disk.
 * Every .tv-viewer element names its description (a JSON script element); its arrays are
 * <script type="application/octet-stream" class="tv-data"> elements: base64 of zlib-compressed byte planes. */
(function () {
  "use strict";

  var ZOOMS = [0.125, 0.25, 0.5, 1, 2, 4, 8, 16, 32];
  var ITEM = { f2: 2, f4: 4, u1: 1, u2: 2, i2: 2, i4: 4 };
  var GREY = [96, 96, 96];
  var CLASS_RGB = { 2: [255, 0, 0], 3: [0, 64, 255], 4: [255, 170, 0] };
  var HALF = (function () {
    var t = new Float32Array(65536);
    for (var h = 0; h < 65536; h++) {
      var s = h & 0x8000 ? -1 : 1, e = (h >> 10) & 0x1f, m = h & 0x3ff;
      t[h] = e === 0 ? s * m * Math.pow(2, -24) : e === 31 ? (m ? NaN : s * Infinity) : s * (1 + m / 1024) * Math.pow(2, e - 15);
    }
    return t;
  })();
  var viewers = [];
  var active = null;

  function b64bytes(text) {
    var bin = atob(text.replace(/\s+/g, "")), out = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }

  function inflate(bytes) {
    var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    return new Response(stream).arrayBuffer().then(function (buf) { return new Uint8Array(buf); });
  }

  function unshuffle(planes, dtype) {
    var k = ITEM[dtype], n = planes.length / k, raw = new Uint8Array(planes.length);
    for (var b = 0; b < k; b++) {
      var off = b * n;
      for (var i = 0; i < n; i++) raw[i * k + b] = planes[off + i];
    }
    var buf = raw.buffer;
    if (dtype === "f2") {
      var h = new Uint16Array(buf), f = new Float32Array(h.length);
      for (var j = 0; j < h.length; j++) f[j] = HALF[h[j]];
      return f;
    }
    var T = { f4: Float32Array, u1: Uint8Array, u2: Uint16Array, i2: Int16Array, i4: Int32Array }[dtype];
    if (!T) throw new Error("unknown dtype " + dtype);
    return new T(buf);
  }

  // blocks: [{name, shape: [..], dtype, b64}] -> a promise of {name: {name, shape, data}}
  function decodeBlocks(blocks) {
    return Promise.all(blocks.map(function (b) {
      return inflate(b64bytes(b.b64)).then(function (planes) {
        return { name: b.name, shape: b.shape, data: unshuffle(planes, b.dtype) };
      });
    })).then(function (list) {
      var out = {};
      list.forEach(function (a) { out[a.name] = a; });
      return out;
    });
  }

  function loadArrays(id) {
    var els = document.querySelectorAll('script.tv-data[data-viewer~="' + id + '"]');
    return decodeBlocks(Array.prototype.map.call(els, function (el) {
      var text = el.textContent;
      if (!text && el.dataset.key) {  // the same bytes as an earlier block of the page (written once)
        var first = document.querySelector('script.tv-data[data-key="' + el.dataset.key + '"]');
        text = first ? first.textContent : "";
      }
      return { name: el.dataset.name, shape: el.dataset.shape.split(",").map(Number), dtype: el.dataset.dtype, b64: text };
    }));
  }

  // -- colour --------------------------------------------------------------------------------------------------
  function srgb(x) {
    if (!(x > 0)) return 0;
    if (x >= 1) return 255;
    return Math.round(255 * (x <= 0.0031308 ? 12.92 * x : 1.055 * Math.pow(x, 1 / 2.4) - 0.055));
  }
  // Narkowicz's ACES fit with FLIP's 0.6 pre-scale (HDR-FLIP's "ACES" tone mapper), then clamped to [0, 1]
  function aces(x) {
    var k0 = 0.6 * 0.6 * 2.51, k1 = 0.6 * 0.03, k3 = 0.6 * 0.6 * 2.43, k4 = 0.6 * 0.59, k5 = 0.14;
    if (!(x > 0)) return 0;
    return Math.min(1, (x * (k0 * x + k1)) / (x * (k3 * x + k4) + k5));
  }
  function lerpStops(stops, t) {
    t = Math.max(0, Math.min(1, t));
    var n = stops.length - 1, k = Math.min(n - 1, Math.floor(t * n)), u = t * n - k, a = stops[k], b = stops[k + 1];
    return [Math.round(a[0] + (b[0] - a[0]) * u), Math.round(a[1] + (b[1] - a[1]) * u), Math.round(a[2] + (b[2] - a[2]) * u)];
  }
  var DIVERGING = [[59, 76, 192], [141, 176, 254], [221, 221, 221], [244, 154, 123], [180, 4, 38]];
  var MAGMA = [[0, 0, 4], [59, 15, 112], [140, 41, 129], [222, 73, 104], [254, 159, 109], [252, 253, 191]];

  // -- one viewer ----------------------------------------------------------------------------------------------
  function Viewer(root, cfg, arrays) {
    this.root = root; this.cfg = cfg; this.a = arrays;
    this.w = cfg.width; this.h = cfg.height;
    this.cur = 0; this.prev = cfg.images.length > 1 ? 1 : 0; this.swipeWith = this.prev; this.swipe = 1;
    this.zoom = null; this.cx = this.w / 2; this.cy = this.h / 2;
    this.ev = 0; this.tone = "clamp"; this.pin = null; this.hover = null;
    this.cache = {}; this.lists = {}; this.listPos = {};
    this.build();
    this.fit();
    this.draw();
    root.dataset.ready = "1";
  }

  Viewer.prototype.el = function (tag, attrs, parent, text) {
    var e = document.createElement(tag);
    Object.keys(attrs || {}).forEach(function (k) { e.setAttribute(k, attrs[k]); });
    if (text !== undefined) e.textContent = text;
    if (parent) parent.appendChild(e);
    return e;
  };

  Viewer.prototype.build = function () {
    var self = this, cfg = this.cfg, root = this.root;
    root.textContent = "";
    var bar = this.el("div", { "class": "tv-bar" }, root);
    this.buttons = cfg.images.map(function (im, k) {
      var b = self.el("button", { type: "button", "data-key": String(k + 1), title: "key " + (k + 1) }, bar, (k + 1) + " " + im.label);
      b.addEventListener("click", function () { self.choose(k); });
      return b;
    });
    var zl = this.el("label", {}, bar, " zoom ");
    this.zoomSel = this.el("select", { "class": "tv-zoom" }, zl);
    this.el("option", { value: "fit" }, this.zoomSel, "fit");
    ZOOMS.forEach(function (z) { self.el("option", { value: String(z) }, self.zoomSel, (z < 1 ? "1/" + (1 / z) : z) + "x"); });
    this.zoomSel.addEventListener("change", function () { self.setZoom(self.zoomSel.value === "fit" ? null : Number(self.zoomSel.value)); });
    var sl = this.el("label", {}, bar, " swipe ");
    this.swipeSel = this.el("select", { "class": "tv-swipe-with", title: "the image right of the swipe line" }, sl);
    cfg.images.forEach(function (im, k) { self.el("option", { value: String(k) }, self.swipeSel, (k + 1) + " " + im.label); });
    this.swipeSel.value = String(this.swipeWith);
    this.swipeSel.addEventListener("change", function () { self.swipeWith = Number(self.swipeSel.value); self.draw(); });
    this.swipeIn = this.el("input", { type: "range", min: "0", max: "1", step: "0.001", value: "1", "class": "tv-swipe" }, sl);
    this.swipeIn.addEventListener("input", function () { self.swipe = Number(self.swipeIn.value); self.draw(); });
    var hdr = cfg.images.some(function (im) { return im.kind === "hdr"; });
    this.hdrBar = this.el("span", { "class": "tv-hdr" }, bar);
    if (hdr) {
      var el = this.el("label", {}, this.hdrBar, " exposure ");
      this.evIn = this.el("input", { type: "range", min: "-10", max: "10", step: "0.25", value: "0", "class": "tv-ev" }, el);
      this.evOut = this.el("span", { "class": "tv-ev-value" }, el, "+0 EV");
      this.evIn.addEventListener("input", function () { self.setEv(Number(self.evIn.value)); });
      var tl = this.el("label", {}, this.hdrBar, " tone map ");
      this.toneSel = this.el("select", { "class": "tv-tone" }, tl);
      this.el("option", { value: "clamp" }, this.toneSel, "clamp");
      this.el("option", { value: "aces" }, this.toneSel, "ACES (as FLIP)");
      this.toneSel.addEventListener("change", function () { self.tone = self.toneSel.value; self.cache = {}; self.draw(); });
    }
    (cfg.lists || []).forEach(function (L) {
      var b = self.el("button", { type: "button", "class": "tv-next", "data-list": L.key, title: "key " + L.key + " (shift: back)" }, bar,
        "next " + L.label + " (" + L.key + ")");
      b.addEventListener("click", function () { self.step(L, 1); });
    });
    var main = this.el("div", { "class": "tv-main" }, root);
    var wrap = this.el("div", { "class": "tv-canvas-wrap" }, main);
    this.canvas = this.el("canvas", { "class": "tv-canvas" }, wrap);
    this.bar = this.el("canvas", { "class": "tv-colorbar", height: "34" }, wrap);
    this.status = this.el("div", { "class": "tv-status" }, wrap);
    this.readout = this.el("table", { "class": "tv-readout" }, main);
    this.sizeCanvas();
    this.events();
  };

  Viewer.prototype.sizeCanvas = function () {
    var dpr = window.devicePixelRatio || 1;
    var avail = Math.max(200, Math.min(this.root.clientWidth - 380, 900));
    var cw = Math.floor(avail), ch = Math.floor(Math.min(640, Math.max(200, cw * this.h / this.w)));
    this.cssW = cw; this.cssH = ch;
    this.canvas.style.width = cw + "px"; this.canvas.style.height = ch + "px";
    this.canvas.width = Math.round(cw * dpr); this.canvas.height = Math.round(ch * dpr);
    this.bar.style.width = cw + "px"; this.bar.width = Math.round(cw * dpr); this.bar.height = Math.round(34 * dpr);
    this.bar.style.height = "34px";
    this.dpr = dpr;
  };

  Viewer.prototype.events = function () {
    var self = this, c = this.canvas, drag = null;
    c.addEventListener("mousedown", function (e) {
      active = self; drag = { x: e.clientX, y: e.clientY, cx: self.cx, cy: self.cy, moved: false }; e.preventDefault();
    });
    window.addEventListener("mouseup", function (e) {
      if (drag && !drag.moved && e.target === c) { self.pin = self.pixelAt(e); self.showReadout(self.pin); self.draw(); }
      drag = null;
    });
    window.addEventListener("mousemove", function (e) {
      if (!drag) return;
      var dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      if (Math.abs(dx) + Math.abs(dy) > 3) drag.moved = true;
      if (drag.moved) { var z = self.scale(); self.cx = drag.cx - dx * self.dpr / z; self.cy = drag.cy - dy * self.dpr / z; self.draw(); }
    });
    c.addEventListener("mousemove", function (e) {
      active = self; self.hover = self.pixelAt(e);
      if (!self.pin) self.showReadout(self.hover);
    });
    c.addEventListener("mouseleave", function () { self.hover = null; if (!self.pin) self.showReadout(null); });
    c.addEventListener("wheel", function (e) {
      e.preventDefault(); active = self;
      var z = self.scale(), k = ZOOMS.findIndex(function (q) { return q >= z * 0.999; });
      if (k < 0) k = ZOOMS.length - 1;
      var nz = e.deltaY < 0 ? ZOOMS[Math.min(ZOOMS.length - 1, ZOOMS[k] > z * 1.001 ? k : k + 1)] : ZOOMS[Math.max(0, k - 1)];
      var p = self.imageXY(e);
      self.zoom = nz;
      self.cx = p[0] - (p[0] - self.cx) * z / nz; self.cy = p[1] - (p[1] - self.cy) * z / nz;
      self.zoomSel.value = String(nz); self.draw();
    }, { passive: false });
    this.root.addEventListener("mouseenter", function () { active = self; });
    this.root.addEventListener("focusin", function () { active = self; });
  };

  Viewer.prototype.scale = function () {  // device pixels per image pixel
    return (this.zoom === null ? this.fitScale : this.zoom) * (this.zoom === null ? 1 : this.dpr);
  };
  Viewer.prototype.fit = function () {
    this.fitScale = Math.min(this.canvas.width / this.w, this.canvas.height / this.h);
  };
  Viewer.prototype.origin = function () {  // device-pixel position of the image's corner, snapped to whole pixels
    var z = this.scale();
    return [Math.round(this.canvas.width / 2 - this.cx * z), Math.round(this.canvas.height / 2 - this.cy * z)];
  };
  Viewer.prototype.imageXY = function (e) {
    var r = this.canvas.getBoundingClientRect(), o = this.origin(), z = this.scale();
    return [((e.clientX - r.left) * this.dpr - o[0]) / z, ((e.clientY - r.top) * this.dpr - o[1]) / z];
  };
  Viewer.prototype.pixelAt = function (e) {
    var p = this.imageXY(e), i = Math.floor(p[0]), j = Math.floor(p[1]);
    return i >= 0 && j >= 0 && i < this.w && j < this.h ? [i, j] : null;
  };
  Viewer.prototype.setZoom = function (z) {
    this.zoom = z; if (z === null) { this.cx = this.w / 2; this.cy = this.h / 2; }
    this.zoomSel.value = z === null ? "fit" : String(z); this.draw();
  };
  Viewer.prototype.setEv = function (ev) {
    this.ev = ev; this.cache = {};
    if (this.evIn) { this.evIn.value = String(ev); this.evOut.textContent = (ev >= 0 ? "+" : "") + ev + " EV"; }
    this.draw();
  };
  Viewer.prototype.choose = function (k) {
    if (k < 0 || k >= this.cfg.images.length) return;
    if (k !== this.cur) { this.prev = this.cur; this.cur = k; }
    this.draw();
  };
  Viewer.prototype.flip = function () { this.choose(this.prev); };

  // the image k as an RGBA bitmap at its own resolution (cached until the exposure or tone map changes)
  Viewer.prototype.bitmap = function (k) {
    if (this.cache[k]) return this.cache[k];
    var im = this.cfg.images[k], w = this.w, h = this.h, n = w * h;
    var off = document.createElement("canvas"); off.width = w; off.height = h;
    var ctx = off.getContext("2d"), img = ctx.createImageData(w, h), px = img.data;
    var arr = this.a[im.data], d = arr ? arr.data : null, ch = arr ? (arr.shape[2] || 1) : 1;
    var gain = (im.exposure || 1) * Math.pow(2, this.ev), tone = this.tone === "aces" ? aces : function (x) { return x; };
    var r = im.range || 1, cls = this.a[this.cfg.class_data || "class"];
    for (var p = 0; p < n; p++) {
      var rgb;
      if (im.kind === "hdr") {
        var q = p * ch;
        rgb = ch >= 3 ? [srgb(tone(d[q] * gain)), srgb(tone(d[q + 1] * gain)), srgb(tone(d[q + 2] * gain))]
          : [srgb(tone(d[q] * gain)), 0, 0];
        if (ch < 3) { rgb[1] = rgb[0]; rgb[2] = rgb[0]; }
      } else if (im.kind === "unit") {
        var u = srgb(d[p]); rgb = [u, u, u];
      } else if (im.kind === "signed") {
        rgb = isNaN(d[p]) ? GREY : lerpStops(DIVERGING, 0.5 + 0.5 * d[p] / r);
      } else if (im.kind === "heat") {
        rgb = isNaN(d[p]) ? GREY : lerpStops(MAGMA, d[p] / r);
      } else {  // overlay: the reference in grey, 60 %, the problem classes in colour
        var c = cls ? cls.data[p] : 1;
        if (CLASS_RGB[c]) rgb = CLASS_RGB[c];
        else {
          var b = d[p * ch] * 0.2126 + (ch >= 3 ? d[p * ch + 1] * 0.7152 + d[p * ch + 2] * 0.0722 : d[p * ch] * 0.7874);
          var g = Math.round(srgb(b * (im.exposure || 1)) * 0.6); rgb = [g, g, g];
        }
      }
      px[4 * p] = rgb[0]; px[4 * p + 1] = rgb[1]; px[4 * p + 2] = rgb[2]; px[4 * p + 3] = 255;
    }
    ctx.putImageData(img, 0, 0);
    this.cache[k] = off;
    return off;
  };

  Viewer.prototype.draw = function () {
    var ctx = this.canvas.getContext("2d"), W = this.canvas.width, H = this.canvas.height, z = this.scale(), o = this.origin();
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#202020"; ctx.fillRect(0, 0, W, H);
    ctx.imageSmoothingEnabled = false;
    var split = this.swipe < 1 && this.swipeWith !== this.cur ? Math.round(W * this.swipe) : W;
    var self = this;
    function paint(k, x0, x1) {
      ctx.save(); ctx.beginPath(); ctx.rect(x0, 0, x1 - x0, H); ctx.clip();
      ctx.drawImage(self.bitmap(k), o[0], o[1], self.w * z, self.h * z);
      ctx.restore();
    }
    paint(this.cur, 0, split);
    if (split < W) {
      paint(this.swipeWith, split, W);
      ctx.fillStyle = "#ffffff"; ctx.fillRect(split - 1, 0, 2, H);
    }
    if (this.pin && z >= 4) {
      ctx.strokeStyle = "#00ff66"; ctx.lineWidth = 2;
      ctx.strokeRect(o[0] + this.pin[0] * z - 1, o[1] + this.pin[1] * z - 1, z + 2, z + 2);
    }
    this.buttons.forEach(function (b, k) { b.classList.toggle("on", k === self.cur); });
    var im = this.cfg.images[this.cur];
    this.root.dataset.image = String(this.cur + 1);
    this.root.dataset.zoom = this.zoom === null ? "fit" : String(this.zoom);
    this.hdrBar.style.visibility = im.kind === "hdr" ? "visible" : "hidden";
    this.status.textContent = (this.cur + 1) + ": " + im.label + (split < W ? "  |  right: " + (this.swipeWith + 1) + " " +
      this.cfg.images[this.swipeWith].label : "") + "  ·  " + (this.zoom === null ? "fit" : this.zoom + "x") +
      "  ·  keys 1-" + this.cfg.images.length + ", Space flip, +/- zoom, 0 fit" +
      (this.cfg.lists && this.cfg.lists.length ? ", " + this.cfg.lists.map(function (L) { return L.key + " next " + L.label; }).join(", ") : "");
    this.colorbar(im);
  };

  Viewer.prototype.colorbar = function (im) {
    var b = this.bar, ctx = b.getContext("2d"), W = b.width, dpr = this.dpr;
    ctx.setTransform(1, 0, 0, 1, 0, 0); ctx.clearRect(0, 0, W, b.height);
    if (im.kind !== "signed" && im.kind !== "heat") { b.style.display = "none"; return; }
    b.style.display = "block";
    var r = im.range || 1, lo = im.kind === "signed" ? -r : 0, x0 = 40 * dpr, x1 = W - 40 * dpr, hh = 12 * dpr;
    for (var x = x0; x < x1; x++) {
      var t = (x - x0) / (x1 - x0), c = lerpStops(im.kind === "signed" ? DIVERGING : MAGMA, t);
      ctx.fillStyle = "rgb(" + c.join(",") + ")"; ctx.fillRect(x, 0, 1, hh);
    }
    ctx.fillStyle = "#222"; ctx.font = (11 * dpr) + "px sans-serif"; ctx.textBaseline = "top";
    ctx.textAlign = "left"; ctx.fillText(fmt(lo), x0, hh + 2 * dpr);
    ctx.textAlign = "center"; ctx.fillText((im.unit || "") + (im.kind === "signed" ? "   (0 in the middle)" : ""), W / 2, hh + 2 * dpr);
    ctx.textAlign = "right"; ctx.fillText(fmt(r), x1, hh + 2 * dpr);
  };

  function fmt(x) {
    if (x === null || x === undefined) return "—";
    if (isNaN(x)) return "NaN";
    if (x === Infinity) return "inf";
    if (Math.abs(x) >= 1e5 || (x !== 0 && Math.abs(x) < 1e-3)) return x.toExponential(3);
    return String(Number(x.toPrecision(4)));
  }

  Viewer.prototype.value = function (name, p) {
    var a = this.a[name]; if (!a) return null;
    var ch = a.shape[2] || 1, q = (p[1] * this.w + p[0]) * ch;
    if (ch === 1) return a.data[q];
    var v = []; for (var c = 0; c < ch; c++) v.push(a.data[q + c]);
    return v;
  };

  Viewer.prototype.showReadout = function (p) {
    var t = this.readout, self = this;
    t.textContent = "";
    function row(k, v, cls) {
      var tr = self.el("tr", cls ? { "data-field": cls } : {}, t);
      self.el("th", {}, tr, k); self.el("td", {}, tr, v);
    }
    if (!p) { row("pixel", "move the cursor over the image (click pins it)"); return; }
    row("pixel (i, j)", "(" + p[0] + ", " + p[1] + ")", "pixel");
    this.cfg.readout.forEach(function (r) {
      var v = self.value(r.data, p), text;
      if (r.kind === "name") text = v === null || v < 0 || v >= r.names.length ? "nothing" : r.names[v];
      else if (r.kind === "bool") text = v ? "yes" : "no";
      else if (r.kind === "class") {
        text = self.cfg.classes[v] || String(v);
        var dd = r.edge ? self.edgeDistance(r.edge, p[0], p[1]) : null;
        if (dd !== null) text += dd < 0 ? ", no reference edge" : ", " + fmt(dd) + " px from the reference edge";
      } else text = Array.isArray(v) ? v.map(fmt).join(", ") : fmt(v);
      row(r.label, text, r.field || r.data);
    });
    if (this.pin) row("", "pinned: click the image again or press Esc to follow the cursor");
  };

  // Euclidean distance (px, between pixel centres) from (x, y) to the nearest non-zero pixel of the mask `name`
  // (-1 when it has none): the boundary pixels in buckets of B x B, searched ring by ring outwards
  Viewer.prototype.edgeDistance = function (name, x, y) {
    var B = 16, g = this.grids && this.grids[name];
    if (!g) {
      var m = this.a[name].data, w = this.w, gw = Math.ceil(this.w / B), gh = Math.ceil(this.h / B), cells = {}, n = 0;
      for (var p = 0; p < m.length; p++) {
        if (!m[p]) continue;
        var px = p % w, py = Math.floor(p / w), c = Math.floor(py / B) * gw + Math.floor(px / B);
        (cells[c] = cells[c] || []).push(px, py); n++;
      }
      g = { cells: cells, gw: gw, gh: gh, n: n };
      this.grids = this.grids || {}; this.grids[name] = g;
    }
    if (!g.n) return -1;
    var cx = Math.floor(x / B), cy = Math.floor(y / B), best = Infinity, rmax = Math.max(g.gw, g.gh);
    for (var r = 0; r <= rmax; r++) {
      if ((r - 1) * B > Math.sqrt(best)) break;  // every unseen cell lies farther than the best found
      for (var j = cy - r; j <= cy + r; j++) {
        for (var i = cx - r; i <= cx + r; i++) {
          if (Math.max(Math.abs(i - cx), Math.abs(j - cy)) !== r || i < 0 || j < 0 || i >= g.gw || j >= g.gh) continue;
          var list = g.cells[j * g.gw + i];
          if (!list) continue;
          for (var k = 0; k < list.length; k += 2) {
            var dx = list[k] - x, dy = list[k + 1] - y, d2 = dx * dx + dy * dy;
            if (d2 < best) best = d2;
          }
        }
      }
    }
    return Math.sqrt(best);
  };

  // the pixels of list L (a class code), ordered by its array, largest first (then row by row)
  Viewer.prototype.listOf = function (L) {
    if (this.lists[L.key]) return this.lists[L.key];
    var cls = this.a[this.cfg.class_data || "class"].data, ord = L.order ? this.a[L.order].data : null, idx = [];
    for (var p = 0; p < cls.length; p++) if (cls[p] === L["class"]) idx.push(p);
    var self = this, w = this.w, then = null;
    if (L.then) {  // ties broken by the distance to the reference edge, farthest first
      then = {};
      idx.forEach(function (p) { then[p] = self.edgeDistance(L.then, p % w, Math.floor(p / w)); });
    }
    function key(p) { var v = ord ? Math.abs(ord[p]) : 0; return isNaN(v) ? -1 : v; }
    idx.sort(function (x, y) { return key(y) - key(x) || (then ? then[y] - then[x] : 0) || x - y; });
    this.lists[L.key] = idx;
    return idx;
  };

  Viewer.prototype.step = function (L, dir) {
    var idx = this.listOf(L);
    if (!idx.length) { this.status.textContent = "no " + L.label + " pixel"; return; }
    var k = this.listPos[L.key] === undefined ? (dir > 0 ? 0 : idx.length - 1) : (this.listPos[L.key] + dir + idx.length) % idx.length;
    this.listPos[L.key] = k;
    var p = idx[k];
    this.pin = [p % this.w, Math.floor(p / this.w)];
    this.cx = this.pin[0] + 0.5; this.cy = this.pin[1] + 0.5;
    if (this.zoom === null || this.zoom < 8) this.zoom = 8;
    this.zoomSel.value = String(this.zoom);
    this.draw(); this.showReadout(this.pin);
    this.status.textContent = L.label + " pixel " + (k + 1) + " of " + idx.length + " (largest error first)  ·  " + this.status.textContent;
  };

  Viewer.prototype.key = function (e) {
    var k = e.key;
    if (/^[1-9]$/.test(k)) { this.choose(Number(k) - 1); return true; }
    if (k === " ") { this.flip(); return true; }
    if (k === "+" || k === "=") { this.stepZoom(1); return true; }
    if (k === "-" || k === "_") { this.stepZoom(-1); return true; }
    if (k === "0") { this.setZoom(null); return true; }
    if (k === "Escape") { this.pin = null; this.showReadout(this.hover); this.draw(); return true; }
    var self = this, hit = false;
    (this.cfg.lists || []).forEach(function (L) {
      if (k.toLowerCase() === L.key) { self.step(L, e.shiftKey ? -1 : 1); hit = true; }
    });
    return hit;
  };
  Viewer.prototype.stepZoom = function (dir) {
    var z = this.zoom === null ? this.fitScale / this.dpr : this.zoom;
    var k = ZOOMS.findIndex(function (q) { return q > z * 1.001; });
    var nz = dir > 0 ? ZOOMS[k < 0 ? ZOOMS.length - 1 : k] : ZOOMS[Math.max(0, (k < 0 ? ZOOMS.length : k) - 2)];
    if (dir < 0 && this.zoom !== null && nz >= this.zoom) nz = ZOOMS[Math.max(0, ZOOMS.indexOf(this.zoom) - 1)];
    this.setZoom(nz);
  };

  document.addEventListener("keydown", function (e) {
    var t = e.target, tag = t && t.tagName;
    if (!active || e.ctrlKey || e.metaKey || e.altKey || tag === "INPUT" && t.type !== "range" || tag === "TEXTAREA") return;
    if (tag === "SELECT" && e.key !== " " && !/^[1-9]$/.test(e.key)) return;
    if (active.key(e)) e.preventDefault();
  });

  function start(root) {
    var cfgEl = document.getElementById(root.dataset.config);
    var cfg = JSON.parse(cfgEl.textContent);
    return loadArrays(cfg.id).then(function (arrays) {
      var v = new Viewer(root, cfg, arrays);
      viewers.push(v);
      if (!active) active = v;
      return v;
    }).catch(function (err) {
      root.textContent = "The image viewer could not read its data: " + err;
      console.error("texval viewer " + cfg.id + ": " + err);
      throw err;
    });
  }

  function startAll() {
    var roots = document.querySelectorAll(".tv-viewer"), jobs = [];
    Array.prototype.forEach.call(roots, function (r) { jobs.push(start(r)); });
    Promise.all(jobs).then(function () { document.body.dataset.viewersReady = String(jobs.length); },
      function () { document.body.dataset.viewersReady = "error"; });
  }
  // -- the sweep page: a click on a plot point or a table row opens that map's images -----------------------------
  function nearestPoint(img, e) {
    var pts = JSON.parse(img.dataset.points || "[]"), r = img.getBoundingClientRect(), best = null, bd = 12 * 12;
    pts.forEach(function (p) {
      var dx = r.left + p.x * r.width - e.clientX, dy = r.top + p.y * r.height - e.clientY, d = dx * dx + dy * dy;
      if (d <= bd) { bd = d; best = p; }
    });
    return best;
  }

  function openUnit(from, u) {
    var scope = from.closest("section") || document.body;
    function own(sel) {  // the section's figures, not the copies an earlier click put in a panel
      return Array.prototype.filter.call(scope.querySelectorAll(sel), function (f) { return !f.closest(".tv-unit"); });
    }
    var figs = own('figure[data-map="' + u.map + '"]');
    if (!figs.length) figs = own('figure[data-res="' + u.res + '"]');
    var panel = panelFor(from);
    var head = document.createElement("p"), hit = null;
    panel.appendChild(head);
    var row = document.createElement("div"); row.className = "thumbs"; panel.appendChild(row);
    figs.forEach(function (f) {
      var c = f.cloneNode(true), img = c.querySelector("img");
      if (f.dataset.bias === u.bias) { c.classList.add("tv-hit"); hit = c; if (img) img.classList.add("zoom"); }
      row.appendChild(c);
    });
    head.textContent = u.text + " — " + (hit ? "its overlay, enlarged (click to shrink)" + (figs.length > 1 ? "; the map's other overlays beside it" : "")
      : figs.length ? "the sweep kept no image at this bias; the overlays of this map:" : "the sweep kept no image of this map");
    document.body.dataset.unitOpened = u.map + "@" + u.bias + (hit ? "" : " (no image)");
    var key = hit && hit.dataset.unit, token = String(Math.random());
    panel.dataset.token = token;
    document.body.dataset.unitViewer = "";
    if (key) {  // the float data of the clicked bias's overlay (V*, V, the classes), written by the sweep
      var root = unitRoot(key);
      panel.appendChild(root);
      unitViewer(root, key, function () { return panel.dataset.token === token; }).then(function (k) {
        if (k) document.body.dataset.unitViewer = k;
      }, function () { document.body.dataset.unitViewer = "error"; });
    }
    panel.scrollIntoView({ block: "nearest" });
  }

  // The panel under the plots or the table that `from` belongs to (made on the first click, emptied on the next).
  function panelFor(from) {
    var host = from.closest(".plots, table") || from, panel = host.nextElementSibling;
    if (!panel || !panel.classList.contains("tv-unit")) {
      panel = document.createElement("div"); panel.className = "tv-unit";
      host.parentNode.insertBefore(panel, host.nextSibling);
    }
    panel.textContent = "";
    return panel;
  }

  // A unit's viewer data: the script viewer/KEY.js (written by the sweep next to report.html) stores it under
  // window.texvalUnitData[KEY]. A <script src> runs in a page opened from disk, where fetch() of the file is refused.
  var UNIT_DIR = "viewer/", unitLoads = {};
  function unitData(key) {
    var have = window.texvalUnitData && window.texvalUnitData[key];
    if (have) return Promise.resolve(have);
    if (!unitLoads[key]) {
      unitLoads[key] = new Promise(function (resolve, reject) {
        var s = document.createElement("script");
        s.src = UNIT_DIR + encodeURIComponent(key) + ".js";
        s.onload = function () {
          var d = window.texvalUnitData && window.texvalUnitData[key];
          if (d) resolve(d); else reject(new Error(s.src + " holds no data for unit " + key));
        };
        s.onerror = function () { delete unitLoads[key]; reject(new Error("cannot read " + s.src + " (next to report.html)")); };
        document.head.appendChild(s);
      });
    }
    return unitLoads[key];
  }

  // Unit `key`'s viewer in `root` (its data and the shared data it names, each script read once); `current()`
  // says whether the panel still wants it (a later click may have replaced it). A promise of the key.
  function unitViewer(root, key, current) {
    return unitData(key).then(function (d) {
      return Promise.all([d].concat((d.shared || []).map(unitData)));
    }).then(function (ds) {
      if (!current()) return null;
      var blocks = [];
      ds.forEach(function (x) { blocks = blocks.concat(x.arrays); });
      return decodeBlocks(blocks).then(function (arrays) {
        if (!current()) return null;
        root.id = ds[0].config.id;
        for (var n = viewers.length - 1; n >= 0; n--) {  // the viewers of panels a later click emptied: let them go
          if (!document.body.contains(viewers[n].root)) viewers.splice(n, 1);
        }
        var v = new Viewer(root, ds[0].config, arrays);
        viewers.push(v); active = v;
        return key;
      });
    }, function (err) {
      root.textContent = "No float viewer for " + key + ": " + err.message + ".";
      console.error("texval viewer: " + err.message);
      throw err;
    });
  }

  function unitRoot(key) {
    var root = document.createElement("div");
    root.className = "tv-viewer"; root.tabIndex = 0; root.dataset.unit = key;
    root.textContent = "loading the float data of " + key + " …";
    return root;
  }

  // A click on a point or a row that names sweep units (space-separated keys): a float viewer per unit, with the
  // section's own figure of that unit beside it.
  function openUnits(from, u) {
    var scope = from.closest("section") || document.body, panel = panelFor(from), keys = u.units.split(/\s+/).filter(Boolean);
    var token = String(Math.random());
    panel.dataset.token = token;
    var head = document.createElement("p");
    head.textContent = u.text + (keys.length > 1 ? " — " + keys.length + " units:" : "");
    panel.appendChild(head);
    document.body.dataset.unitOpened = "";
    var jobs = keys.map(function (key) {
      var box = document.createElement("div"); box.className = "tv-unit-box"; panel.appendChild(box);
      Array.prototype.forEach.call(scope.querySelectorAll("figure[data-unit]"), function (f) {
        if (f.dataset.unit === key && !f.closest(".tv-unit")) box.appendChild(f.cloneNode(true));
      });
      var root = unitRoot(key);
      box.appendChild(root);
      return unitViewer(root, key, function () { return panel.dataset.token === token; });
    });
    panel.scrollIntoView({ block: "nearest" });
    Promise.all(jobs).then(function (ks) {
      if (panel.dataset.token === token) document.body.dataset.unitOpened = ks.join(" ");
    }, function () { if (panel.dataset.token === token) document.body.dataset.unitOpened = "error"; });
  }

  document.addEventListener("click", function (e) {
    var t = e.target, img = t.closest && t.closest("img.tv-plot");
    if (img) {
      var p = nearestPoint(img, e);
      if (p) { if (p.units) openUnits(img, p); else openUnit(img, p); }
      return;
    }
    var tr = t.closest && t.closest("tr.tv-unit-row");
    if (tr && tr.dataset.units) openUnits(tr, { units: tr.dataset.units, text: tr.dataset.text });
    else if (tr) openUnit(tr, { map: tr.dataset.map, res: tr.dataset.res, bias: tr.dataset.bias, text: tr.dataset.text });
  });

  window.texvalViewers = viewers;
  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", startAll); else startAll();
})();
