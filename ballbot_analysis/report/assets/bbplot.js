/* bbplot: the interactive figures of ballbot-analysis' reports and index (offline, no
 * dependencies). Each <div class="bbfig"> holds its figure as JSON in a
 * <script type="application/json"> child; this draws it as SVG and lets the reader
 * zoom (wheel; with Shift the y axis too), pan (drag), reset (double click) and read
 * values (hover). Panels of a figure with link_x share their x range.
 * After drawing, <body data-bbplot="N"> counts the figures drawn; errors are listed in
 * data-bberrors. With #bbplot-selftest in the address, the first figure is zoomed and
 * hovered by synthetic events and the outcome written to data-bbselftest. */
(function () {
  "use strict";
  var NS = "http://www.w3.org/2000/svg";
  var PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                 "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
  var VIRIDIS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  var M = {l: 62, r: 14, t: 24, b: 38};
  var errors = [];

  function el(tag, attrs, parent) {
    var e = document.createElementNS(NS, tag);
    for (var k in attrs) { e.setAttribute(k, attrs[k]); }
    if (parent) { parent.appendChild(e); }
    return e;
  }
  function fmt(v) {
    if (v === null || v === undefined || !isFinite(v)) { return "–"; }
    var a = Math.abs(v);
    if (a !== 0 && (a < 1e-4 || a >= 1e5)) { return v.toExponential(2); }
    return String(+v.toPrecision(4));
  }
  function niceTicks(lo, hi, n, log) {
    var out = [], v, k;
    if (log) {
      for (k = Math.floor(Math.log10(lo)); k <= Math.ceil(Math.log10(hi)); k++) {
        v = Math.pow(10, k);
        if (v >= lo * 0.999 && v <= hi * 1.001) { out.push(v); }
      }
      if (out.length >= 2) { return out; }
      out = [];
    }
    var span = hi - lo;
    if (!(span > 0)) { return [lo]; }
    var raw = span / n, mag = Math.pow(10, Math.floor(Math.log10(raw))), r = raw / mag;
    var step = (r < 1.5 ? 1 : r < 3 ? 2 : r < 7 ? 5 : 10) * mag;
    for (v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) {
      out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
    }
    return out;
  }
  function viridis(f) {
    f = Math.max(0, Math.min(1, f)) * (VIRIDIS.length - 1);
    var i = Math.min(VIRIDIS.length - 2, Math.floor(f)), w = f - i, a = VIRIDIS[i],
        b = VIRIDIS[i + 1];
    return "rgb(" + [0, 1, 2].map(function (j) {
      return Math.round(a[j] + w * (b[j] - a[j]));
    }).join(",") + ")";
  }
  function date(unix) {
    return new Date(unix * 1000).toISOString().slice(0, 16).replace("T", " ");
  }
  function range(a) {  // [min, max] by a loop (apply() overflows on long arrays)
    var lo = Infinity, hi = -Infinity;
    for (var i = 0; i < a.length; i++) {
      if (a[i] < lo) { lo = a[i]; }
      if (a[i] > hi) { hi = a[i]; }
    }
    return [lo, hi];
  }
  function finite(v, log) { return v !== null && isFinite(v) && (!log || v > 0); }

  function extent(panel) {
    var xs = [], ys = [];
    (panel.series || []).forEach(function (s) {
      if (s.kind === "bar") {
        s.y.forEach(function (y) { if (finite(y, panel.ylog)) { ys.push(y); } });
        return;
      }
      if (s.kind === "box") {
        s.stats.forEach(function (b) {
          if (!b) { return; }
          [b.lo, b.hi].concat(b.out || []).forEach(function (y) {
            if (finite(y, panel.ylog)) { ys.push(y); }
          });
        });
        return;
      }
      ["lo", "hi"].forEach(function (k) {
        (s[k] || []).forEach(function (y) { if (finite(y, panel.ylog)) { ys.push(y); } });
      });
      s.x.forEach(function (x, i) {
        if (finite(x, panel.xlog) && finite(s.y[i], panel.ylog)) { xs.push(x); ys.push(s.y[i]); }
      });
    });
    (panel.hlines || []).forEach(function (h) { if (finite(h.y, panel.ylog)) { ys.push(h.y); } });
    (panel.hspans || []).forEach(function (h) {
      [h.y0, h.y1].forEach(function (y) { if (finite(y, panel.ylog)) { ys.push(y); } });
    });
    var bx = range(xs), by = range(ys);
    var box = {x0: bx[0], x1: bx[1], y0: by[0], y1: by[1]};
    if (panel.categories) { box.x0 = -0.6; box.x1 = panel.categories.length - 0.4; }
    if (!isFinite(box.x0)) { box.x0 = 0; box.x1 = 1; }
    if (!isFinite(box.y0)) { box.y0 = 0; box.y1 = 1; }
    if (panel.bars_from_zero && !panel.ylog) { box.y0 = Math.min(0, box.y0); box.y1 = Math.max(0, box.y1); }
    ["x", "y"].forEach(function (a) {
      var log = panel[a + "log"], lo = box[a + "0"], hi = box[a + "1"];
      if (log) {
        var f = hi > lo ? Math.pow(hi / lo, 0.04) : 2;
        box[a + "0"] = lo / f; box[a + "1"] = hi * f;
      } else if (!(a === "x" && panel.categories)) {
        var pad = hi > lo ? 0.04 * (hi - lo) : (Math.abs(lo) || 1) * 0.1;
        box[a + "0"] = lo - pad; box[a + "1"] = hi + pad;
      }
    });
    return box;
  }

  function Panel(fig, spec, host, width) {
    this.fig = fig; this.spec = spec; this.width = width; this.host = host;
    this.height = spec.height || 240;
    this.home = extent(spec);
    this.view = Object.assign({}, this.home);
    this.svg = el("svg", {width: width, height: this.height, "class": "bbpanel"}, host);
    this.tip = document.createElement("div");
    this.tip.className = "bbtip";
    host.appendChild(this.tip);
    this.colors = {};
    var self = this;
    (spec.series || []).forEach(function (s, i) {
      self.colors[i] = s.color || PALETTE[i % PALETTE.length];
    });
    this.bind();
    this.draw();
  }
  Panel.prototype.w = function () { return this.width - M.l - M.r; };
  Panel.prototype.h = function () { return this.height - M.t - M.b; };
  Panel.prototype.fx = function (v) { return this.spec.xlog ? Math.log10(v) : v; };
  Panel.prototype.fy = function (v) { return this.spec.ylog ? Math.log10(v) : v; };
  Panel.prototype.sx = function (v) {
    var a = this.fx(this.view.x0), b = this.fx(this.view.x1);
    return M.l + (this.fx(v) - a) / (b - a) * this.w();
  };
  Panel.prototype.sy = function (v) {
    var a = this.fy(this.view.y0), b = this.fy(this.view.y1);
    return M.t + this.h() - (this.fy(v) - a) / (b - a) * this.h();
  };
  Panel.prototype.ix = function (px) {  // screen -> data
    var a = this.fx(this.view.x0), b = this.fx(this.view.x1);
    var v = a + (px - M.l) / this.w() * (b - a);
    return this.spec.xlog ? Math.pow(10, v) : v;
  };
  Panel.prototype.iy = function (py) {
    var a = this.fy(this.view.y0), b = this.fy(this.view.y1);
    var v = a + (M.t + this.h() - py) / this.h() * (b - a);
    return this.spec.ylog ? Math.pow(10, v) : v;
  };

  Panel.prototype.draw = function () {
    var s = this.spec, svg = this.svg, self = this, v = this.view;
    while (svg.firstChild) { svg.removeChild(svg.firstChild); }
    var id = "bbclip" + (Panel.count = (Panel.count || 0) + 1);
    var clip = el("clipPath", {id: id}, el("defs", {}, svg));
    el("rect", {x: M.l, y: M.t, width: this.w(), height: this.h()}, clip);
    el("rect", {x: M.l, y: M.t, width: this.w(), height: this.h(), fill: "#fff",
                stroke: "#999"}, svg);
    var grid = el("g", {"class": "bbgrid"}, svg);
    var xt = s.categories ? s.categories.map(function (_, i) { return i; })
                          : niceTicks(v.x0, v.x1, Math.max(2, this.w() / 90), s.xlog);
    xt.forEach(function (t) {
      if (t < v.x0 || t > v.x1) { return; }
      var x = self.sx(t);
      el("line", {x1: x, x2: x, y1: M.t, y2: M.t + self.h(), stroke: "#eee"}, grid);
      var lab = el("text", {x: x, y: M.t + self.h() + 14, "text-anchor": "middle",
                            "font-size": 10}, grid);
      lab.textContent = s.categories ? s.categories[t] : s.xdate ? date(t) : fmt(t);
    });
    niceTicks(v.y0, v.y1, Math.max(2, this.h() / 45), s.ylog).forEach(function (t) {
      if (t < v.y0 || t > v.y1) { return; }
      var y = self.sy(t);
      el("line", {x1: M.l, x2: M.l + self.w(), y1: y, y2: y, stroke: "#eee"}, grid);
      var lab = el("text", {x: M.l - 4, y: y + 3, "text-anchor": "end", "font-size": 10},
                   grid);
      lab.textContent = fmt(t);
    });
    var plot = el("g", {"clip-path": "url(#" + id + ")"}, svg);
    var top = M.t, bottom = M.t + this.h(), left = M.l, right = M.l + this.w();
    (s.spans || []).forEach(function (p) {
      var a = self.sx(p.x0), b = self.sx(p.x1);
      el("rect", {x: Math.min(a, b), y: top, width: Math.abs(b - a), height: bottom - top,
                  fill: p.color || "#2ca02c", "fill-opacity": p.alpha || 0.1}, plot);
    });
    (s.hspans || []).forEach(function (p) {
      var a = self.sy(p.y0), b = self.sy(p.y1);
      el("rect", {x: left, y: Math.min(a, b), width: right - left, height: Math.abs(b - a),
                  fill: p.color || "#2ca02c", "fill-opacity": p.alpha || 0.12}, plot);
    });
    (s.vlines || []).forEach(function (p) {
      var x = self.sx(p.x);
      el("line", {x1: x, x2: x, y1: top, y2: bottom, stroke: p.color || "#999",
                  "stroke-dasharray": p.dash === false ? "" : "2,3"}, plot);
    });
    (s.hlines || []).forEach(function (p) {
      var y = self.sy(p.y);
      el("line", {x1: left, x2: right, y1: y, y2: y, stroke: p.color || "#999",
                  "stroke-dasharray": p.dash === false ? "" : "5,4"}, plot);
    });
    (s.series || []).forEach(function (ser, i) { self.drawSeries(plot, ser, self.colors[i]); });
    this.cross = el("line", {x1: -10, x2: -10, y1: top, y2: bottom, stroke: "#555",
                             "stroke-width": 0.5}, svg);
    var legend = (s.series || []).filter(function (q) { return q.label; });
    var ly = M.t + 12;
    legend.forEach(function (ser) {
      var i = s.series.indexOf(ser), x = right - 8;
      var t = el("text", {x: x - 22, y: ly + 3, "text-anchor": "end", "font-size": 10}, svg);
      t.textContent = ser.label;
      el("line", {x1: x - 18, x2: x, y1: ly, y2: ly, stroke: self.colors[i],
                  "stroke-width": 2, "stroke-dasharray": ser.dash ? "5,3" : ""}, svg);
      ly += 13;
    });
    if (s.xlabel) {
      el("text", {x: M.l + this.w() / 2, y: this.height - 6, "text-anchor": "middle",
                  "font-size": 11}, svg).textContent = s.xlabel;
    }
    if (s.ylabel) {
      el("text", {x: 12, y: M.t + this.h() / 2, "text-anchor": "middle", "font-size": 11,
                  transform: "rotate(-90 12 " + (M.t + this.h() / 2) + ")"}, svg)
        .textContent = s.ylabel;
    }
    if (s.title) {
      el("text", {x: M.l, y: 15, "font-size": 11, "font-weight": "bold"}, svg)
        .textContent = s.title;
    }
  };

  Panel.prototype.drawSeries = function (g, ser, color) {
    var self = this, s = this.spec, n = ser.y.length, d = [], i, pen = false;
    if (ser.kind === "bar") {
      var base = s.ylog ? this.view.y0 : 0;
      ser.y.forEach(function (y, k) {
        if (!finite(y, s.ylog)) { return; }
        var x = self.sx(k), y0 = self.sy(base), y1 = self.sy(y);
        el("rect", {x: x - 0.3 * self.w() / s.categories.length, y: Math.min(y0, y1),
                    width: 0.6 * self.w() / s.categories.length, height: Math.abs(y1 - y0),
                    fill: (ser.colors && ser.colors[k]) || color}, g);
      });
      return;
    }
    if (ser.kind === "box") {
      var bw = 0.5 * self.w() / s.categories.length;
      ser.stats.forEach(function (b, k) {
        if (!b) { return; }
        var x = self.sx(k), q1 = self.sy(b.q1), q3 = self.sy(b.q3);
        el("line", {x1: x, x2: x, y1: self.sy(b.lo), y2: self.sy(b.hi), stroke: color}, g);
        el("rect", {x: x - bw / 2, y: Math.min(q1, q3), width: bw,
                    height: Math.max(1, Math.abs(q3 - q1)), fill: "#fff", stroke: color}, g);
        el("line", {x1: x - bw / 2, x2: x + bw / 2, y1: self.sy(b.med), y2: self.sy(b.med),
                    stroke: color, "stroke-width": 2}, g);
        (b.out || []).forEach(function (y) {
          el("circle", {cx: x, cy: self.sy(y), r: 2.5, fill: "none", stroke: color}, g);
        });
      });
      return;
    }
    if (ser.kind === "points") {
      var cr = range((ser.c || [0, 1]).filter(function (q) { return finite(q, false); }));
      var lo = cr[0], hi = cr[1];
      for (i = 0; i < n; i++) {
        if (!finite(ser.x[i], s.xlog) || !finite(ser.y[i], s.ylog)) { continue; }
        if (ser.lo && finite(ser.lo[i], s.ylog) && finite(ser.hi[i], s.ylog)) {
          el("line", {x1: self.sx(ser.x[i]), x2: self.sx(ser.x[i]), y1: self.sy(ser.lo[i]),
                      y2: self.sy(ser.hi[i]), stroke: color, "stroke-width": 1.2}, g);
        }
        el("circle", {cx: self.sx(ser.x[i]), cy: self.sy(ser.y[i]), r: ser.size || 1.6,
                      fill: ser.c ? viridis((ser.c[i] - lo) / ((hi - lo) || 1)) : color}, g);
      }
      return;
    }
    for (i = 0; i < n; i++) {
      var x = ser.x[i], y = ser.y[i];
      if (!finite(x, s.xlog) || !finite(y, s.ylog)) { pen = false; continue; }
      var px = self.sx(x).toFixed(1), py = self.sy(y).toFixed(1);
      if (ser.kind === "step" && pen) { d.push("H" + px, "V" + py); continue; }
      d.push((pen ? "L" : "M") + px + "," + py);
      pen = true;
    }
    el("path", {d: d.join(""), fill: "none", stroke: color, "stroke-width": ser.width || 1,
                "stroke-dasharray": ser.dash ? "5,3" : ""}, g);
  };

  Panel.prototype.nearest = function (ser, x) {  // index of the sample nearest x
    var lo = 0, hi = ser.x.length - 1;
    if (hi < 0) { return -1; }
    while (hi - lo > 1) {
      var mid = (lo + hi) >> 1;
      if (ser.x[mid] < x) { lo = mid; } else { hi = mid; }
    }
    return Math.abs(ser.x[lo] - x) <= Math.abs(ser.x[hi] - x) ? lo : hi;
  };

  Panel.prototype.hover = function (px, py) {
    var s = this.spec, self = this, rows = [];
    if (px < M.l || px > M.l + this.w() || py < M.t || py > M.t + this.h()) {
      this.tip.style.display = "none";
      this.cross.setAttribute("x1", -10); this.cross.setAttribute("x2", -10);
      return "";
    }
    var x = this.ix(px);
    if (s.categories) {
      var k = Math.round(x);
      if (k >= 0 && k < s.categories.length) {
        rows.push(s.categories[k]);
        (s.series || []).forEach(function (ser) {
          var b = ser.kind === "box" ? ser.stats[k] : null;
          rows.push(b ? "median " + fmt(b.med) + ", quartiles " + fmt(b.q1) + " to " +
                        fmt(b.q3) + ", " + b.n + " runs"
                      : (ser.label || "") + " " + fmt(ser.y[k]));
        });
      }
    } else {
      rows.push((s.xlabel || this.fig.xlabel || "x").replace(/ \(.*$/, "") + " = " +
                (s.xdate ? date(x) : fmt(x)));
      (s.series || []).forEach(function (ser) {
        if (ser.kind === "points") {
          var best = -1, bd = 1e18;
          for (var i = 0; i < ser.x.length; i++) {
            var dx = self.sx(ser.x[i]) - px, dy = self.sy(ser.y[i]) - py, dd = dx * dx + dy * dy;
            if (dd < bd) { bd = dd; best = i; }
          }
          if (best >= 0 && bd < 400) {
            rows.push((ser.names ? ser.names[best] + ": " : "") +
                      (ser.label || "") + " (" + fmt(ser.x[best]) + ", " + fmt(ser.y[best]) + ")" +
                      (ser.lo ? " [" + fmt(ser.lo[best]) + ", " + fmt(ser.hi[best]) + "]" : "") +
                      (ser.c ? " at " + fmt(ser.c[best]) + (ser.c_label ? " " + ser.c_label : "") : ""));
          }
          return;
        }
        var j = self.nearest(ser, x);
        if (j >= 0) { rows.push((ser.label || "") + ": " + fmt(ser.y[j])); }
      });
      this.cross.setAttribute("x1", px); this.cross.setAttribute("x2", px);
    }
    this.tip.textContent = "";
    rows.forEach(function (r) {
      var line = document.createElement("div");
      line.textContent = r;
      self.tip.appendChild(line);
    });
    this.tip.style.display = rows.length ? "block" : "none";
    var top = this.svg.getBoundingClientRect().top - this.host.getBoundingClientRect().top;
    this.tip.style.left = Math.min(px + 14, this.width - 160) + "px";
    this.tip.style.top = (top + py + 10) + "px";
    return rows.join("; ");
  };

  Panel.prototype.zoom = function (px, py, factor, both) {
    var self = this, v = this.view, s = this.spec;
    function scale(lo, hi, at, log) {
      var f = function (q) { return log ? Math.log10(q) : q; };
      var g = function (q) { return log ? Math.pow(10, q) : q; };
      var a = f(lo), b = f(hi), c = f(at);
      return [g(c + (a - c) * factor), g(c + (b - c) * factor)];
    }
    if (!s.categories) {
      var nx = scale(v.x0, v.x1, this.ix(px), s.xlog);
      this.fig.setX(nx[0], nx[1], this);
    }
    if (both || s.equal) {
      var ny = scale(v.y0, v.y1, this.iy(py), s.ylog);
      v.y0 = ny[0]; v.y1 = ny[1];
    }
    this.draw();
    void self;
  };

  Panel.prototype.bind = function () {
    var self = this, drag = null;
    function pos(e) {
      var r = self.svg.getBoundingClientRect();
      return [e.clientX - r.left, e.clientY - r.top];
    }
    this.svg.addEventListener("wheel", function (e) {
      e.preventDefault();
      var p = pos(e);
      self.zoom(p[0], p[1], e.deltaY > 0 ? 1.25 : 0.8, e.shiftKey);
    }, {passive: false});
    this.svg.addEventListener("mousedown", function (e) {
      drag = {p: pos(e), view: Object.assign({}, self.view)};
    });
    window.addEventListener("mouseup", function () { drag = null; });
    this.svg.addEventListener("mousemove", function (e) {
      var p = pos(e);
      if (!drag) { self.hover(p[0], p[1]); return; }
      var v = drag.view, s = self.spec;
      if (!s.categories) {
        var f = function (q) { return s.xlog ? Math.log10(q) : q; };
        var g = function (q) { return s.xlog ? Math.pow(10, q) : q; };
        var dx = (p[0] - drag.p[0]) / self.w() * (f(v.x1) - f(v.x0));
        self.fig.setX(g(f(v.x0) - dx), g(f(v.x1) - dx), self);
      }
      if (e.shiftKey || s.equal) {
        var fy = function (q) { return s.ylog ? Math.log10(q) : q; };
        var gy = function (q) { return s.ylog ? Math.pow(10, q) : q; };
        var dy = (p[1] - drag.p[1]) / self.h() * (fy(v.y1) - fy(v.y0));
        self.view.y0 = gy(fy(v.y0) + dy); self.view.y1 = gy(fy(v.y1) + dy);
      }
      self.draw();
    });
    this.svg.addEventListener("mouseleave", function () { self.hover(-1, -1); });
    this.svg.addEventListener("dblclick", function () { self.fig.reset(); });
  };

  function Figure(host, spec) {
    var self = this;
    this.spec = spec;
    this.panels = [];
    this.xlabel = ((spec.panels || []).filter(function (p) { return p.xlabel; }).pop() || {}).xlabel;
    var width = Math.max(320, Math.min(spec.width || 1000, host.clientWidth || 1000));
    host.style.position = "relative";
    (spec.panels || []).forEach(function (p) {
      self.panels.push(new Panel(self, p, host, width));
    });
  }
  Figure.prototype.setX = function (x0, x1, from) {
    var link = this.spec.link_x;
    this.panels.forEach(function (p) {
      if (p === from || link) {
        p.view.x0 = x0; p.view.x1 = x1;
        if (p !== from) { p.draw(); }
      }
    });
  };
  Figure.prototype.reset = function () {
    this.panels.forEach(function (p) { p.view = Object.assign({}, p.home); p.draw(); });
  };

  function selftest(fig) {
    var p = fig.panels[0], before = [p.view.x0, p.view.x1];
    var r = p.svg.getBoundingClientRect();
    var cx = r.left + M.l + p.w() / 2, cy = r.top + M.t + p.h() / 2;
    p.svg.dispatchEvent(new WheelEvent("wheel", {deltaY: -100, clientX: cx, clientY: cy,
                                                 bubbles: true, cancelable: true}));
    var after = [p.view.x0, p.view.x1];
    p.svg.dispatchEvent(new MouseEvent("mousemove", {clientX: cx, clientY: cy, bubbles: true}));
    var tip = p.tip.textContent;
    var linked = fig.panels.every(function (q) { return q.view.x0 === p.view.x0; });
    p.svg.dispatchEvent(new MouseEvent("dblclick", {bubbles: true}));
    var reset = p.view.x0 === before[0] && p.view.x1 === before[1];
    return JSON.stringify({zoomed: (after[1] - after[0]) / (before[1] - before[0]),
                           tip: tip, linked: linked, reset: reset});
  }

  function main() {
    var figs = [];
    var hosts = document.querySelectorAll("div.bbfig");
    for (var i = 0; i < hosts.length; i++) {
      if (hosts[i].getAttribute("data-drawn")) { continue; }  // (a notebook runs us again)
      hosts[i].setAttribute("data-drawn", "1");
      try {
        var data = hosts[i].querySelector("script[type='application/json']");
        figs.push(new Figure(hosts[i], JSON.parse(data.textContent)));
      } catch (err) {
        errors.push(String(err && err.stack || err));
      }
    }
    document.body.setAttribute("data-bbplot", String(
      document.querySelectorAll("div.bbfig[data-drawn]").length));
    if (location.hash.indexOf("bbplot-selftest") >= 0 && figs.length) {
      try { document.body.setAttribute("data-bbselftest", selftest(figs[0])); } catch (err) {
        errors.push(String(err && err.stack || err));
      }
    }
    document.body.setAttribute("data-bberrors", errors.join(" | "));
  }
  window.addEventListener("error", function (e) {
    errors.push(String(e.message));
    document.body && document.body.setAttribute("data-bberrors", errors.join(" | "));
  });
  if (document.readyState === "loading") {
    document.addEventListener("DOMContentLoaded", main);
  } else {
    main();
  }
}());
