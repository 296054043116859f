/* lmorph studio: the page. Plain JavaScript, no build step; uPlot (vendored) draws time series.
 * Everything is computed by the server (the same Python as the CLI); this file edits, asks and
 * draws. State that makes a view shareable lives in the URL hash (compressed JSON). */
"use strict";

const $ = (sel) => document.querySelector(sel);
const SVGNS = "http://www.w3.org/2000/svg";
const CLAMP = 1e-6; // the error plot's floor (log scale): smaller errors are drawn there, and it says so
const S = {
  path: null, source: "untitled.toml", saved: null, kind: null, tab: "derive",
  validation: null, derive: null, grow: null, run: null, dstep: 0, gstep: 0,
  sel: null, runFrame: 0, resultsPath: "", pendingView: false,
};
window.studio = S;

// ------------------------------------------------------------------------------------ utils
function el(tag, attrs = {}, ...kids) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v;
    else if (k === "text") e.textContent = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else if (v !== null && v !== undefined && v !== false) e.setAttribute(k, v === true ? "" : v);
  }
  for (const kid of kids) if (kid !== null && kid !== undefined) e.append(kid);
  return e;
}
function sv(tag, attrs = {}, parent = null) {
  const e = document.createElementNS(SVGNS, tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== null && v !== undefined) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}
const fmt = (v, d = 3) => (v === null || v === undefined ? "–" : typeof v === "number" ? (Number.isInteger(v) ? String(v) : String(+v.toPrecision(d))) : String(v));
function esc(s) { return s.replace(/&/g, "&amp;").replace(/</g, "&lt;").replace(/>/g, "&gt;"); }
function debounce(fn, ms) { let t = null; return (...a) => { clearTimeout(t); t = setTimeout(() => fn(...a), ms); }; }
function toast(msg, bad = false) {
  const t = $("#toast"); t.textContent = msg; t.className = "show" + (bad ? " bad" : "");
  clearTimeout(toast.t); toast.t = setTimeout(() => { t.className = ""; }, bad ? 6000 : 2500);
}
function download(name, data, type) {
  const url = URL.createObjectURL(data instanceof Blob ? data : new Blob([data], { type }));
  const a = el("a", { href: url, download: name }); document.body.append(a); a.click(); a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 2000);
}
function baseName(p) { return (p || "untitled.toml").split("/").pop(); }

// ------------------------------------------------------------------------------------ API
// Each browser tab is its own client: its derivations, growths, validations and runs supersede
// only its own (another tab's jobs are left alone). The token came in the first load's query
// (the server answered with an HttpOnly cookie); it is dropped from the address bar.
const CLIENT = (() => { const a = new Uint8Array(12); crypto.getRandomValues(a); return "c" + [...a].map((b) => b.toString(16).padStart(2, "0")).join(""); })();
S.client = CLIENT;
if (/[?&]token=/.test(location.search)) history.replaceState(null, "", location.pathname + location.hash);
async function api(path, body, opts = {}) {
  if (body !== undefined && body !== null && typeof body === "object" && !Array.isArray(body)) body = { client: CLIENT, ...body };
  const init = body === undefined ? {} : { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) };
  let r;
  try { r = await fetch(path, { ...init, signal: opts.signal }); }
  catch (e) { if (e.name === "AbortError") return { ok: false, status: 0, cancelled: true, data: {} }; return { ok: false, status: 0, data: { errors: [{ message: "the studio server is not reachable" }] } }; }
  let data = {};
  try { data = await r.json(); } catch (e) { data = { errors: [{ message: `bad answer (${r.status})` }] }; }
  return { ok: r.ok, status: r.status, cancelled: r.status === 409 && data.cancelled, reason: data.reason || null, data };
}
const busy = { n: 0, channel: null, timer: null };
function setBusy(label, channel) {
  busy.n += 1; busy.channel = channel; $("#busy").textContent = label + "…";
  clearTimeout(busy.timer); busy.timer = setTimeout(() => { $("#btn-cancel").hidden = false; }, 300);
}
function clearBusy() {
  busy.n = Math.max(0, busy.n - 1);
  if (busy.n === 0) { $("#busy").textContent = ""; $("#btn-cancel").hidden = true; clearTimeout(busy.timer); }
}
$("#btn-cancel").addEventListener("click", () => { if (busy.channel) api("/api/cancel", { channel: busy.channel }); });
function docBody(extra = {}) { return { text: code.value, source: S.source, seed: seedValue(), ...extra }; }
function seedValue() { const v = $("#seed").value.trim(); return v === "" ? null : Math.max(0, parseInt(v, 10)); }
// a view whose request was cancelled (not superseded by a newer one of this tab) keeps its old
// drawing marked stale, with the reason; an error clears it
function markStale(view, reason) {
  const v = $(`#view-${view}`); v.classList.toggle("stale", !!reason);
  let note = v.querySelector(".stalenote");
  if (!reason) { if (note) note.remove(); return; }
  if (!note) { note = el("div", { class: "stalenote" }); v.querySelector(".controls").after(note); }
  note.textContent = `not up to date: ${reason}`;
}
function cancelledHow(r, view) { if (r.reason && !r.reason.startsWith("superseded")) markStale(view, r.reason); }
function showErrors(target, errors) {
  target.innerHTML = "";
  for (const e of errors || []) target.append(el("div", { class: "errtext", text: (e.line ? `line ${e.line}: ` : "") + e.message }));
}

// ------------------------------------------------------------------------------------ editor
const code = $("#code"), hl = $("#highlight"), gutter = $("#gutter");
function highlightLine(line) {
  let out = "", rest = line;
  const m = /^(\s*)(\[\[?[^\]]*\]\]?)(.*)$/.exec(line);
  if (m) return esc(m[1]) + `<span class="h">${esc(m[2])}</span>` + highlightValue(m[3]);
  const k = /^(\s*)([A-Za-z0-9_."'+\-\[\]]+?)(\s*=)(.*)$/.exec(line);
  if (k && !/^\s*#/.test(line)) { out = esc(k[1]) + `<span class="k">${esc(k[2])}</span>` + esc(k[3]); rest = k[4]; }
  return out + highlightValue(rest);
}
function highlightValue(s) {
  let out = "", i = 0;
  while (i < s.length) {
    const c = s[i];
    if (c === "#") { out += `<span class="c">${esc(s.slice(i))}</span>`; break; }
    if (c === '"' || c === "'") {
      let j = i + 1; while (j < s.length && s[j] !== c) { if (s[j] === "\\" && c === '"') j++; j++; }
      out += `<span class="s">${esc(s.slice(i, j + 1))}</span>`; i = j + 1; continue;
    }
    const n = /^(-?\d[\d_]*(\.\d+)?([eE][+-]?\d+)?|true|false|inf|nan)/.exec(s.slice(i));
    if (n && (i === 0 || /[\s=\[,{(]/.test(s[i - 1]))) { out += `<span class="n">${esc(n[0])}</span>`; i += n[0].length; continue; }
    out += esc(c); i++;
  }
  return out;
}
function errorLines() {
  const m = new Map();
  for (const e of (S.validation && S.validation.errors) || []) if (e.line) m.set(e.line, (m.get(e.line) ? m.get(e.line) + "\n" : "") + e.message);
  return m;
}
function renderEditor() {
  const lines = code.value.split("\n"), errs = errorLines();
  hl.innerHTML = lines.map((l, i) => (errs.has(i + 1) ? `<span class="el">${highlightLine(l) || " "}</span>` : highlightLine(l))).join("\n") + "\n";
  const g = document.createDocumentFragment();
  lines.forEach((_, i) => {
    const d = el("div", { text: String(i + 1), "data-line": i + 1 });
    if (errs.has(i + 1)) { d.className = "err"; d.title = errs.get(i + 1); d.addEventListener("click", () => gotoLine(i + 1)); }
    g.append(d);
  });
  gutter.innerHTML = ""; gutter.append(g);
  syncScroll();
}
function syncScroll() { hl.scrollTop = code.scrollTop; hl.scrollLeft = code.scrollLeft; gutter.scrollTop = code.scrollTop; }
code.addEventListener("scroll", syncScroll);
function gotoLine(n) {
  const lines = code.value.split("\n"); let a = 0;
  for (let i = 0; i < n - 1 && i < lines.length; i++) a += lines[i].length + 1;
  code.focus(); code.setSelectionRange(a, a + (lines[n - 1] || "").length);
  code.scrollTop = Math.max(0, (n - 5) * 18);
  syncScroll();
}
code.addEventListener("keydown", (e) => {
  if (e.key === "Tab") { e.preventDefault(); document.execCommand("insertText", false, "  "); }
  if ((e.ctrlKey || e.metaKey) && e.key === "s") { e.preventDefault(); save(false); }
});
code.addEventListener("input", () => { renderEditor(); changed(); });
function setText(text, { keepUndo = false } = {}) {
  if (keepUndo && document.activeElement !== null) {
    const old = code.value; let a = 0, b = 0;
    while (a < old.length && a < text.length && old[a] === text[a]) a++;
    while (b < old.length - a && b < text.length - a && old[old.length - 1 - b] === text[text.length - 1 - b]) b++;
    const focused = document.activeElement;
    code.focus(); code.setSelectionRange(a, old.length - b);
    if (!document.execCommand("insertText", false, text.slice(a, text.length - b))) code.setRangeText(text.slice(a, text.length - b));
    if (focused && focused !== code) focused.focus();
  } else code.value = text;
  renderEditor();
}
function markSaved() { $("#docname").classList.toggle("modified", S.saved !== code.value); }

// validation as you type
let valSeq = 0;
const validate = debounce(async () => {
  const seq = ++valSeq;
  const r = await api("/api/validate", { text: code.value, source: S.source });
  if (seq !== valSeq || (r.cancelled && (r.reason || "").startsWith("superseded"))) return;
  // a text too large to check, or a check stopped for its time, is said (not the old result kept)
  if (!r.ok) r.data = { ok: false, kind: S.kind, errors: r.cancelled ? [{ message: r.reason }] : r.data.errors || [{ message: `validation failed (${r.status})` }], sliders: [], symbols: {} };
  const wasFileOnly = FILE_ONLY.has(S.kind);
  S.validation = r.data; S.kind = r.data.kind;
  $("#dockind").textContent = r.data.kind || "";
  if (FILE_ONLY.has(S.kind)) { fileOnlyNote(); showFileForm(); if (S.tab === "derive" || S.tab === "grow") setTab("results"); }
  else if (wasFileOnly) clearFileOnlyNote();
  renderProblems(); renderEditor(); renderSliders();
  if (S.pendingView) { S.pendingView = false; if ($("#autorun").checked) refreshView(); }
}, 120);
function renderProblems() {
  const box = $("#problems"); box.innerHTML = "";
  const v = S.validation; if (!v) return;
  if (v.ok) { box.append(el("div", { class: "ok", text: `✓ valid ${v.kind} file (${S.source})` })); return; }
  for (const e of v.errors) box.append(el("div", { class: "p", "data-line": e.line || "", text: (e.line ? `line ${e.line}: ` : "") + e.message, onclick: () => e.line && gotoLine(e.line) }));
}
function changed() {
  S.resultShown = false; // the text changed: a study or evolution file's form shows it again
  markSaved(); validate(); saveHash();
  S.pendingView = true; S.stale = { derive: true, grow: true };
}
// sliders: numbers of the text; a move edits the text through the server (comments kept)
let sliderKeys = "";
const slidersBusy = { inflight: false, next: null };
function renderSliders() {
  const list = (S.validation && S.validation.sliders) || [];
  const keys = list.map((s) => s.key).join("|");
  const box = $("#sliders");
  if (keys === sliderKeys) {
    for (const s of list) {
      const row = box.querySelector(`[data-key="${CSS.escape(s.key)}"]`);
      if (row && !row.contains(document.activeElement)) { row.querySelector("input[type=range]").value = s.value; row.querySelector("input[type=number]").value = s.value; }
    }
    return;
  }
  sliderKeys = keys; box.innerHTML = "";
  if (!list.length) box.append(el("em", { text: "no numbers to slide in this text" }));
  for (const s of list) {
    const range = el("input", { type: "range", min: s.min, max: s.max, step: s.step, value: s.value });
    const num = el("input", { type: "number", min: s.min, step: s.step, value: s.value });
    const apply = (v) => { num.value = v; range.value = v; setValue(s.key, s.int ? parseInt(v, 10) : parseFloat(v)); };
    range.addEventListener("input", () => apply(range.value));
    num.addEventListener("change", () => apply(num.value));
    box.append(el("div", { class: "sl", "data-key": s.key, title: `line ${s.line}` }, el("span", { class: "k", text: s.key, onclick: () => gotoLine(s.line) }), range, num));
  }
}
async function setValue(key, value) {
  if (!Number.isFinite(value)) return;
  if (slidersBusy.inflight) { slidersBusy.next = [key, value]; return; }
  slidersBusy.inflight = true;
  const r = await api("/api/set", { text: code.value, key, value });
  slidersBusy.inflight = false;
  if (r.ok) { setText(r.data.text, { keepUndo: true }); changed(); }
  else toast(r.data.errors.map((e) => e.message).join("\n"), true);
  if (slidersBusy.next) { const [k, v] = slidersBusy.next; slidersBusy.next = null; setValue(k, v); }
}

// ------------------------------------------------------------------------------------ files
async function openFile(path) {
  const r = await api(`/api/file?path=${encodeURIComponent(path)}`);
  if (!r.ok) { toast(r.data.errors.map((e) => e.message).join("\n"), true); return false; }
  S.kind = r.data.kind || S.kind;
  loadDoc(r.data.text, r.data.path, r.data.text);
  return true;
}
function loadDoc(text, path, saved) {
  S.path = path; S.source = path || "untitled.toml"; S.saved = saved;
  S.formOut = null; if (fileJob.id === null) fileJob.status = ""; // a study form's folder is per file
  $("#docname").textContent = S.source; setText(text); S.derive = S.grow = null; S.dstepInit = true;
  $("#r-out").value = defaultOut();
  changed();
}
async function openDefault() {
  const r = await api("/api/default");
  loadDoc(r.data.text, null, null); S.source = "paper.toml"; $("#docname").textContent = "paper.toml (embedded default)"; changed();
}
async function save(as) {
  let path = S.path;
  if (as || !path) { path = await pickPath("Save as", path || "untitled.toml", true); if (!path) return; }
  let r = await api("/api/file", { path, text: code.value, overwrite: !as || path === S.path });
  if (r.status === 409 && confirm(`${path} exists. Replace it?`)) r = await api("/api/file", { path, text: code.value, overwrite: true });
  if (!r.ok) { toast(r.data.errors.map((e) => e.message).join("\n"), true); return; }
  S.path = r.data.path; S.source = r.data.path; S.saved = code.value;
  $("#docname").textContent = S.source; markSaved(); toast(`saved ${S.path}`); validate(); saveHash();
}
$("#btn-save").addEventListener("click", () => save(false));
$("#btn-saveas").addEventListener("click", () => save(true));
$("#btn-open").addEventListener("click", async () => {
  const p = await pickPath("Open", "", false); if (!p) return;
  if (p.kind) { setTab("results"); openResult(p.path); } else openFile(p.path);
});
$("#examples").addEventListener("change", (e) => { if (e.target.value) openFile(e.target.value); e.target.value = ""; });

// the file dialog (open and save as)
function pickPath(title, initial, saving) {
  const dlg = $("#dlg");
  $("#dlg-title").textContent = title; $("#dlg-save-row").hidden = !saving; $("#dlg-ok").hidden = !saving;
  $("#dlg-name").value = saving ? initial : ""; $("#dlg-msg").textContent = "";
  const start = saving && initial.includes("/") ? initial.slice(0, initial.lastIndexOf("/")) : "";
  return new Promise((resolve) => {
    let done = false;
    const finish = (v) => { if (!done) { done = true; dlg.close(); resolve(v); } };
    const list = async (dir) => {
      const r = await api(`/api/files?path=${encodeURIComponent(dir)}`);
      if (!r.ok) { $("#dlg-msg").textContent = r.data.errors[0].message; return; }
      $("#dlg-path").textContent = "/" + r.data.path;
      const box = $("#dlg-list"); box.innerHTML = "";
      if (r.data.parent !== null) box.append(el("div", { class: "dir", text: "..", onclick: () => list(r.data.parent) }));
      for (const e of r.data.entries) {
        const row = el("div", { class: e.type, text: e.name }, e.kind ? el("span", { class: "kind", text: e.kind }) : null);
        row.addEventListener("click", () => {
          if (e.type === "dir" && e.kind && !saving) finish({ path: e.path, kind: e.kind });
          else if (e.type === "dir") list(e.path);
          else if (saving) $("#dlg-name").value = e.path;
          else finish({ path: e.path, kind: null });
        });
        box.append(row);
      }
      if (saving) { const n = $("#dlg-name"); const base = n.value.split("/").pop(); n.value = (r.data.path ? r.data.path + "/" : "") + base; }
    };
    $("#dlg-ok").onclick = (ev) => { ev.preventDefault(); finish($("#dlg-name").value.trim() || null); };
    $("#dlg-cancel").onclick = (ev) => { ev.preventDefault(); finish(null); };
    dlg.onclose = () => finish(null);
    list(start); dlg.showModal();
  });
}

// ------------------------------------------------------------------------------------ tabs
function setTab(t) {
  S.tab = t;
  for (const b of document.querySelectorAll("#tabs button")) b.classList.toggle("active", b.dataset.tab === t);
  for (const v of document.querySelectorAll(".view")) v.classList.toggle("active", v.id === `view-${t}`);
  if (t === "results" && !$("#f-list").childElementCount) listResults(S.resultsPath);
  if ((t === "derive" || t === "grow") && (!S[t] || (S.stale && S.stale[t]))) refreshView();
  if (t === "run" && S.run) { if (S.errorPlotWidth !== $("#r-error").clientWidth) drawErrorPlot(S.run); drawRunFrame(); }
  saveHash();
}
for (const b of document.querySelectorAll("#tabs button")) b.addEventListener("click", () => { S.tabChosen = true; if (S.tab === b.dataset.tab && b.dataset.tab !== "results") refreshView(); else setTab(b.dataset.tab); });
function fileOnlyNote() {
  // a study, evolution or random-network file is run by its own command; the views say so
  const k = S.kind, cmd = k === "study" ? "lmorph study" : k === "evolution" ? "lmorph evolve" : null;
  const text = `${S.source} is a ${k} file` + (cmd ? `: run it with ${cmd} ${S.source} -o DIR, then open DIR in the Results view` : " (a [random] table: a generator genome for lmorph evolve)");
  for (const v of ["derive", "grow", "run"]) {
    const box = $(`#view-${v}`); let n = box.querySelector(".kindnote");
    if (!n) { n = el("div", { class: "note kindnote" }); box.querySelector(".controls").after(n); }
    n.textContent = text;
  }
}
// a study or evolution file in the Results view: an editable form of the keys its text writes
// (each edit goes into the text in place, comments kept, and is checked as the CLI checks it: the
// errors stand at their keys), Save (the studio's write rules), the command that runs it and the
// folder it writes, which opens here once it exists; then its resolved settings
// a value in its field: a string as it is, a list as TOML writes it (read back with JSON.parse)
function formText(v) { return Array.isArray(v) ? `[${v.map((x) => JSON.stringify(x)).join(", ")}]` : String(v); }
async function setFormValue(key, value) {
  const r = await api("/api/set", { text: code.value, key, value });
  if (r.ok) { setText(r.data.text, { keepUndo: true }); changed(); }
  else toast(r.data.errors.map((e) => e.message).join("\n"), true);
}
// a study or evolution run from its form: one per tab, its progress kept over the form's redraws
const fileJob = { id: null, status: "" };
function fileStatus(text) { fileJob.status = text; const n = $("#ff-status"); if (n) n.textContent = text; const b = $("#ff-run"); if (b) b.textContent = fileJob.id !== null ? "Cancel" : "Run"; }
async function runFile() {
  if (fileJob.id) { api(`/api/jobs/${fileJob.id}/cancel`, {}); return; }
  if (fileJob.id !== null) return; // (its POST is on its way)
  fileJob.id = ""; fileStatus("starting…");
  const out = S.formOut, r = await api("/api/runfile", { text: code.value, source: S.source, out });
  if (!r.ok) { fileJob.id = null; fileStatus(r.data.errors.map((e) => e.message).join("\n")); return; }
  const id = fileJob.id = r.data.job; fileStatus("running…");
  const es = new EventSource(`/api/jobs/${id}/events`);
  es.onmessage = async (m) => {
    const ev = JSON.parse(m.data);
    if (ev.type === "progress") fileStatus(`${ev.phase} ${ev.done} / ${ev.total} · ${ev.t.toFixed(1)} s`);
    if (ev.type !== "end") return;
    es.close(); fileJob.id = null;
    if (ev.state === "done") { fileStatus(`done: ${out}`); openResult(out); }
    else if (ev.state === "cancelled") fileStatus(`cancelled: ${ev.reason || "cancelled"} (${out} resumes where it stopped)`);
    else fileStatus((ev.errors || []).map((e) => e.message).join("\n"));
  };
  es.onerror = () => { if (fileJob.id !== id) es.close(); };
}
function showFileForm() {
  // (a result folder opened since the file was: a late validation leaves its view alone)
  const v = S.validation, box = $("#f-detail"); if (!v || !FILE_ONLY.has(v.kind) || S.resultShown) return;
  const focus = document.activeElement && document.activeElement.dataset ? document.activeElement.dataset.key : null;
  box.innerHTML = "";
  const cmd = v.kind === "study" ? "lmorph study" : v.kind === "evolution" ? "lmorph evolve" : null;
  box.append(el("h3", { text: `${v.kind} file ${S.source}` }));
  const fields = v.fields || [], keys = new Set(fields.map((f) => f.key));
  // an error stands at the field it names (or the field under the table it names), else above
  const at = new Map(), loose = [];
  for (const e of v.errors || []) {
    const k = e.key && (keys.has(e.key) ? e.key : fields.map((f) => f.key).find((f) => f.startsWith(e.key + ".") || f.startsWith(e.key + "[")));
    if (k) { if (!at.has(k)) at.set(k, []); at.get(k).push(e); } else loose.push(e);
  }
  if (loose.length) showErrors(box, loose);
  if (fields.length) {
    const rows = fields.map((f) => {
      const typed = typeof f.value, inp = typed === "boolean" ? el("input", { type: "checkbox", "data-key": f.key }) : el("input", { type: "text", class: "mono", "data-key": f.key, value: formText(f.value), spellcheck: "false" });
      if (typed === "boolean") inp.checked = f.value;
      inp.addEventListener("change", () => {
        let value;
        if (typed === "boolean") value = inp.checked;
        else if (typed === "number") { value = Number(inp.value.trim()); if (inp.value.trim() === "" || !Number.isFinite(value)) { toast(`${f.key}: not a number: ${inp.value}`, true); return; } }
        else if (typed === "string") value = inp.value;
        else { try { value = JSON.parse(inp.value); } catch (err) { toast(`${f.key}: not a list: ${inp.value} (write it as in TOML: ["a", "b"])`, true); return; } }
        setFormValue(f.key, value);
      });
      const errs = at.get(f.key) || [];
      return el("tr", { class: errs.length ? "bad" : "", "data-key": f.key },
        el("td", { class: "l mono", title: `line ${f.line}`, text: f.key, onclick: () => gotoLine(f.line) }),
        el("td", { class: "l" }, inp, ...errs.map((e) => el("div", { class: "errtext", text: e.message }))));
    });
    box.append(el("table", { class: "fileform", "data-testid": "file-form" }, ...rows));
    if (focus) { const again = box.querySelector(`input[data-key="${CSS.escape(focus)}"]`); if (again) again.focus(); }
  }
  const save_ = el("button", { class: "primary", text: "Save", title: "save the file (.toml files only; its mode is kept)", onclick: () => save(false) });
  if (!cmd) { box.append(el("p", {}, save_)); return; }
  const stem = baseName(S.source).replace(/\.toml$/, "");
  const out = el("input", { type: "text", class: "mono", id: "ff-out", value: S.formOut || `results/${stem}`, title: "the folder the command writes (-o)" });
  const line = el("span", { class: "mono", "data-testid": "file-command" });
  const say = () => { S.formOut = out.value.trim(); line.textContent = `${cmd} ${S.source} -o ${S.formOut || "DIR"}`; };
  out.addEventListener("input", say); say();
  const runb = el("button", { id: "ff-run", text: fileJob.id !== null ? "Cancel" : "Run", title: `${cmd} in this studio (serially, in this tab's run worker), then its results open here` , onclick: () => runFile() });
  box.append(el("p", {}, save_, " ", runb, " ", el("button", { text: "open results", title: "open the folder the command wrote", onclick: () => S.formOut && openResult(S.formOut) }), " ", out));
  box.append(el("p", { class: "info" }, "the same from a terminal: ", line), el("div", { id: "ff-status", class: "note", text: fileJob.status }));
  if (v.ok && v.settings) box.append(el("h4", { text: "resolved settings" }), el("table", { "data-testid": "file-settings" }, ...Object.entries(v.settings).map(([k, x]) => el("tr", {}, el("td", { class: "l", text: k }), el("td", { class: "l", text: Array.isArray(x) ? x.join(", ") : x && typeof x === "object" ? JSON.stringify(x) : fmt(x) })))));
}
function clearFileOnlyNote() { for (const n of document.querySelectorAll(".kindnote")) n.remove(); }
function refreshView() {
  if (FILE_ONLY.has(S.kind)) { fileOnlyNote(); return; }
  clearFileOnlyNote();
  if (S.stale) S.stale[S.tab] = false;
  if (S.tab === "derive") runDerive();
  else if (S.tab === "grow") runGrow();
  else if (S.tab === "run" && $("#autorun").checked && S.run && S.run.live) startRun(true);
}
$("#seed").addEventListener("change", () => { S.derive = S.grow = null; saveHash(); refreshView(); });
$("#autorun").addEventListener("change", () => { if ($("#autorun").checked) refreshView(); });

// ------------------------------------------------------------------------------------ derive
let deriveSeq = 0;
async function runDerive() {
  const seq = ++deriveSeq; setBusy("deriving", "derive");
  const r = await api("/api/derive", docBody({ channel: "derive" }));
  clearBusy();
  if (seq !== deriveSeq) return;
  if (r.cancelled) { cancelledHow(r, "derive"); return; }
  markStale("derive", null);
  if (!r.ok) { S.derive = null; $("#d-turtle").hidden = true; showErrors($("#d-info"), r.data.errors); $("#d-before").textContent = $("#d-after").textContent = ""; $("#d-counts").innerHTML = ""; $("#d-chart").innerHTML = ""; return; }
  S.derive = r.data;
  const n = r.data.iterations;
  $("#d-step").max = n; S.dstep = Math.min(S.dstep, n);
  if (S.dstepInit && !S.restoring) S.dstep = n;
  S.dstepInit = false;
  drawDerive();
}
function moduleSpans(text, ops, modules, rewritten = null) {
  const frag = document.createDocumentFragment();
  const names = [...modules].sort((a, b) => b.length - a.length);
  let i = 0, k = 0;
  while (i < text.length && k < 4000) {
    let name = names.find((m) => text.startsWith(m, i)) || text[i];
    let j = i + name.length;
    if (text[j] === "(") { const c = text.indexOf(")", j); j = c < 0 ? text.length : c + 1; }
    const cls = `op-${ops[name] || (/[\[\]]/.test(name) ? "push" : "noop")}` + (rewritten && rewritten.has(name) ? " rw" : "");
    frag.append(el("span", { class: cls, text: text.slice(i, j) }));
    i = j; k++;
  }
  if (i < text.length) frag.append(document.createTextNode(text.slice(i)));
  return frag;
}
function drawDerive() {
  const d = S.derive; if (!d) return;
  const i = S.dstep, st = d.steps[i], prev = d.steps[Math.max(0, i - 1)];
  $("#d-step").value = i;
  $("#d-label").textContent = `iteration ${i} / ${d.iterations}`;
  const pred = d.predicted_lengths ? ` · predicted length ${d.predicted_lengths[i].toLocaleString()}` : " · lengths not predictable (context, guards or stochastic rules)";
  let size = "";
  if (d.network_size && i === d.iterations) size = ` · network at most ${d.network_size.masses_at_most} masses (${d.network_size.fixed} inputs and anchors), ${d.network_size.springs_at_most} springs`;
  $("#d-info").textContent = `seed ${d.seed} · length ${st.length.toLocaleString()}${pred}${size}`;
  $("#d-before-h").textContent = i === 0 ? "axiom" : `word ${i - 1} (before step ${i}), ${prev.length.toLocaleString()} modules`;
  $("#d-after-h").textContent = `word ${i}, ${st.length.toLocaleString()} modules${st.truncated ? " (shown in part)" : ""}`;
  const b = $("#d-before"), a = $("#d-after");
  b.innerHTML = ""; a.innerHTML = "";
  // the modules rewritten by this step are marked in the word before it (a rule's predecessor)
  const rw = i > 0 ? new Set(d.rewritten || []) : null;
  b.append(moduleSpans(i === 0 ? st.text : prev.text, d.symbols, d.modules, rw));
  a.append(moduleSpans(st.text, d.symbols, d.modules));
  drawTurtle(d, i);
  if (st.truncated) a.append(el("span", { class: "info", text: " …" }));
  // counts per iteration
  const syms = [...new Set(d.steps.flatMap((s) => Object.keys(s.counts)))].sort();
  const head = el("tr", {}, el("th", { text: "iter." }), el("th", { text: "length" }), d.predicted_lengths ? el("th", { text: "predicted" }) : null, ...syms.map((s) => el("th", { class: `op-${d.symbols[s] || ""}`, text: s })));
  const rows = d.steps.map((s, j) => el("tr", { class: j === i ? "cur" : "", onclick: () => { S.dstep = j; drawDerive(); saveHash(); } },
    el("td", { text: j }), el("td", { text: s.length.toLocaleString() }), d.predicted_lengths ? el("td", { text: d.predicted_lengths[j].toLocaleString() }) : null,
    ...syms.map((x) => el("td", { text: (s.counts[x] || 0).toLocaleString() }))));
  const t = el("table", { id: "d-table" }, head, ...rows);
  $("#d-counts").innerHTML = ""; $("#d-counts").append(t);
  drawLengthChart(d, i);
}
function drawLengthChart(d, cur) {
  // one chart per derivation, kept while stepping (its zoom too): only the bars are redrawn
  const box = $("#d-chart");
  let c = S.lengthChart;
  if (!c || c.d !== d || !c.view.svg.isConnected) {
    box.innerHTML = "";
    const W = 360, H = 200, n = d.steps.length, maxL = Math.max(...d.steps.map((s) => s.length), 1);
    const log = maxL > 1000, val = (v) => (log ? Math.log10(Math.max(v, 1)) : v), top = val(maxL);
    c = S.lengthChart = { d, cur, view: null };
    c.view = new ChartView(box, {
      W, H, title: "derivation", axes: "xy", plot: { x0: 40, y0: 24, x1: W - 10, y1: H - 24 },
      domain: { x: [-0.5, n - 0.5], y: [0, top * 1.02] },
      draw: (v) => {
        const base = v.Y(0), bw = v.X(1) - v.X(0);
        d.steps.forEach((s, j) => {
          const x = v.X(j - 0.5), y = v.Y(val(s.length));
          if (x + bw < v.plot.x0 || x > v.plot.x1) return;
          const r = sv("rect", { x: x + 1, y: Math.min(y, base), width: Math.max(1, bw - 2), height: Math.abs(base - y), fill: j === c.cur ? "#1b6ac9" : "#90caf9", "data-iteration": j }, v.marks);
          r.addEventListener("click", () => { S.dstep = j; drawDerive(); saveHash(); });
          if (bw >= 12) sv("text", { x: x + bw / 2, y: H - 10, "text-anchor": "middle" }, v.axis).textContent = j;
        });
      },
    });
    sv("text", { x: 4, y: 14 }, c.view.fixed).textContent = `word length${log ? " (log)" : ""}, max ${maxL.toLocaleString()}`;
  }
  if (c.cur !== cur) { c.cur = cur; c.view.redraw(); }
}
$("#d-step").addEventListener("input", (e) => { S.dstep = +e.target.value; drawDerive(); saveHash(); });
$("#d-first").addEventListener("click", () => { S.dstep = 0; drawDerive(); saveHash(); });
$("#d-prev").addEventListener("click", () => { S.dstep = Math.max(0, S.dstep - 1); drawDerive(); saveHash(); });
$("#d-next").addEventListener("click", () => { if (S.derive) { S.dstep = Math.min(S.derive.iterations, S.dstep + 1); drawDerive(); saveHash(); } });
$("#d-last").addEventListener("click", () => { if (S.derive) { S.dstep = S.derive.iterations; drawDerive(); saveHash(); } });
$("#d-speed").addEventListener("change", () => { if (dTimer) { $("#d-play").click(); $("#d-play").click(); } });
// a plain grammar's word drawn by the turtle (ABOP, L-Py): one path per kind, updated in place
function drawTurtle(d, i) {
  const box = $("#d-turtle");
  if (!d.turtle) { box.hidden = true; S.turtleView = null; return; }
  box.hidden = false;
  const t = d.turtle.steps[i], segs = t.segments, moves = t.moves;
  const pts = segs.concat(moves).flatMap((s) => [[s[0], s[1]], [s[2], s[3]]]);
  const b = worldBox(pts.length ? pts : [[0, 0]], null, 0.5);
  let v = S.turtleView;
  if (!v || v.d !== d || !v.view.svg.isConnected) {
    const line = (cls) => (g, x, y) => sv("line", { class: cls, x1: x - 8, y1: y, x2: x + 8, y2: y }, g);
    const legend = [{ label: "F: line", draw: line("ttl") }, { label: "new this step", draw: line("ttl rewritten") }, { label: "f: move", draw: line("ttl move") }];
    const view = new WorldView(box, b, "turtle", { legend, unit: "steps" });
    v = S.turtleView = { d, view, lines: sv("path", { class: "ttl", d: "", "data-testid": "turtle-lines" }, view.g), fresh: sv("path", { class: "ttl rewritten", d: "", "data-testid": "turtle-new" }, view.g), moves: sv("path", { class: "ttl move", d: "" }, view.g) };
  }
  const path = (list) => list.map((s) => `M${s[0]},${s[1]}L${s[2]},${s[3]}`).join("");
  // the rewritten modules on the drawing: the lines step i drew that the word before it did not
  // (either direction; the turtle's counterpart of the modules marked in the word before)
  const key = (s) => `${s[0]},${s[1]},${s[2]},${s[3]}`, back = (s) => `${s[2]},${s[3]},${s[0]},${s[1]}`;
  let fresh = [];
  if (i > 0) { const old = new Set(d.turtle.steps[i - 1].segments.map(key)); fresh = segs.filter((s) => !old.has(key(s)) && !old.has(back(s))); }
  v.lines.setAttribute("d", path(segs)); v.fresh.setAttribute("d", path(fresh)); v.moves.setAttribute("d", path(moves));
  v.view.bounds = b; if (!v.view.moved) v.view.fit();
  const tu = d.turtle;
  v.view.setLabel(`iteration ${i}: ${segs.length.toLocaleString()} lines${i > 0 ? `, ${fresh.length.toLocaleString()} new` : ""} · turns of ${fmt(tu.angle_deg)}°${tu.given ? "" : " (no [turtle] table: 90°)"}${t.complete ? "" : " · shown in part"}`);
}
let dTimer = null;
$("#d-play").addEventListener("click", () => {
  if (dTimer) { clearInterval(dTimer); dTimer = null; $("#d-play").textContent = "play"; return; }
  if (!S.derive) return;
  if (S.dstep >= S.derive.iterations) S.dstep = 0;
  $("#d-play").textContent = "pause";
  dTimer = setInterval(() => {
    if (!S.derive || S.dstep >= S.derive.iterations) { clearInterval(dTimer); dTimer = null; $("#d-play").textContent = "play"; return; }
    S.dstep++; drawDerive();
  }, 1000 / +$("#d-speed").value);
});
// keys: space plays or pauses the current view, ← → step, Home End go to the start or the end
document.addEventListener("keydown", (e) => {
  const t = e.target;
  if (e.ctrlKey || e.metaKey || e.altKey || (t && (t.closest("input, textarea, select, dialog") || t.isContentEditable))) return;
  const ids = { derive: ["d-play", "d-prev", "d-next", "d-first", "d-last"], grow: ["g-play", "g-prev", "g-next", "g-first", "g-last"] }[S.tab];
  const k = ["Space", "ArrowLeft", "ArrowRight", "Home", "End"].indexOf(e.code === "Space" ? "Space" : e.key);
  if (k < 0) return;
  e.preventDefault();
  if (ids) { $("#" + ids[k]).click(); return; }
  if (S.tab === "run" && S.run) {
    if (k === 0) { $("#r-play").click(); return; }
    const n = S.run.frames.time.length;
    S.runFrame = k === 1 ? Math.max(0, S.runFrame - 1) : k === 2 ? Math.min(n - 1, S.runFrame + 1) : k === 3 ? 0 : n - 1;
    drawRunFrame(); saveHash();
  }
});

// ------------------------------------------------------------------------------------ grow
let growSeq = 0;
async function runGrow() {
  const seq = ++growSeq; setBusy("growing", "grow");
  const bseed = $("#g-bseed").value.trim();
  const r = await api("/api/grow", docBody({ channel: "grow", baselines: $("#g-baselines").checked, baseline_seed: bseed === "" ? null : parseInt(bseed, 10) }));
  clearBusy();
  if (seq !== growSeq) return;
  if (r.cancelled) { cancelledHow(r, "grow"); return; }
  markStale("grow", null);
  if (!r.ok) { S.grow = null; S.growScene = null; $("#g-figure").innerHTML = ""; showErrors($("#g-figure"), r.data.errors); $("#g-stats").textContent = ""; $("#g-events").innerHTML = ""; $("#g-baseline-row").hidden = true; return; }
  const g = r.data; S.grow = g;
  g.nFixed = g.trace.kinds.filter((k) => k !== 0).length;
  const E = g.events ? g.events.length : 0;
  $("#g-step").max = E;
  S.gstep = S.restoring ? Math.min(S.gstep, E) : E;
  renderEvents(); drawGrow(); renderBaselines(); saveHash();
}
// ------------------------------------------------------------------------------------ drawings
// Every drawing of the world is a WorldView: world coordinates (y up) in the SVG's viewBox, kept
// at the element's aspect ratio; drag pans, the wheel zooms around the pointer, double-click or
// "fit" fits. Masses keep MASS_PX pixels whatever the zoom (their geometry is set again when the
// scale changes, never per step); strokes are in pixels (non-scaling-stroke). The HUD (legend,
// scale bar in world units, the step or time) is drawn in pixels over the world, transparent to
// the pointer, and goes into the exports as it is shown.
const MASS_PX = 4.5;
function worldBox(points, region, pad = 1.5) {
  let xs = points.map((p) => p[0]), ys = points.map((p) => p[1]);
  if (region) {
    if (region.shape === "disc") { xs.push(region.center[0] - region.radius, region.center[0] + region.radius); ys.push(region.center[1] - region.radius, region.center[1] + region.radius); }
    else { xs.push(region.min[0], region.max[0]); ys.push(region.min[1], region.max[1]); }
  }
  if (!xs.length) { xs = [-1, 1]; ys = [-1, 1]; }
  const x0 = Math.min(...xs) - pad, x1 = Math.max(...xs) + pad, y0 = Math.min(...ys) - pad, y1 = Math.max(...ys) + pad;
  return { x0, y0, w: Math.max(x1 - x0, 1e-9), h: Math.max(y1 - y0, 1e-9) };
}
function niceLength(x) { const p = 10 ** Math.floor(Math.log10(x)); for (const m of [1, 2, 5]) if (m * p >= x) return m * p; return 10 * p; }
class WorldView {
  constructor(box, bounds, title, { legend = [], unit = "" } = {}) {
    box.innerHTML = "";
    this.box = box; this.bounds = bounds; this.legend = legend; this.unit = unit;
    this.svg = sv("svg", { class: "viewsvg", "data-title": title, preserveAspectRatio: "xMidYMid meet" }, box);
    this.bg = sv("rect", { class: "bg", fill: "#ffffff" }, this.svg);
    this.g = sv("g", { transform: "scale(1,-1)" }, this.svg);
    this.hud = sv("g", { class: "hud" }, this.svg);
    this.sized = []; this.onscale = []; this.label = "";
    const fit = el("button", { class: "fitbtn", title: "fit the drawing (or double-click it)", text: "fit", onclick: () => this.fit() });
    box.append(fit);
    this.fit();
    this.hook();
    // a new size: fitted again if the user has not moved the view, else the same centre and scale
    this.seen = this.size().join("x");
    new ResizeObserver(() => {
      const now = this.size().join("x"); if (now === this.seen || !this.svg.isConnected) return;
      const [ow] = this.seen.split("x").map(Number); this.seen = now;
      if (!this.moved) { this.fit(); return; }
      const [cw, ch] = this.size(), u = this.vb.w / (ow || cw), cx = this.vb.x0 + this.vb.w / 2, cy = this.vb.y0 + this.vb.h / 2;
      this.vb = { x0: cx - (cw * u) / 2, y0: cy - (ch * u) / 2, w: cw * u, h: ch * u }; this.apply(true);
    }).observe(this.svg);
  }
  size() { const r = this.svg.getBoundingClientRect(); return [r.width || 600, r.height || 400]; }
  fit() {
    const b = this.bounds, [cw, ch] = this.size();
    let w = b.w, h = b.h;
    if (w / h < cw / ch) w = (h * cw) / ch; else h = (w * ch) / cw;
    this.vb = { x0: b.x0 - (w - b.w) / 2, y0: b.y0 - (h - b.h) / 2, w, h }; this.moved = false;
    this.apply(true);
  }
  upp() { return this.vb.w / this.size()[0]; } // world units per pixel
  apply(scaled) {
    const v = this.vb;
    this.svg.setAttribute("viewBox", `${v.x0} ${-(v.y0 + v.h)} ${v.w} ${v.h}`);
    this.bg.setAttribute("x", v.x0); this.bg.setAttribute("y", -(v.y0 + v.h)); this.bg.setAttribute("width", v.w); this.bg.setAttribute("height", v.h);
    if (scaled) { const r = this.radius(); for (const m of this.sized) placeMass(m, r); for (const f of this.onscale) f(); }
    this.drawHud();
  }
  radius() { return MASS_PX * this.upp(); }
  world(ev) { // the world point under a pointer event
    const r = this.svg.getBoundingClientRect(), v = this.vb;
    return [v.x0 + ((ev.clientX - r.left) / r.width) * v.w, v.y0 + v.h - ((ev.clientY - r.top) / r.height) * v.h];
  }
  zoom(f, at) {
    const v = this.vb, [x, y] = at;
    this.vb = { x0: x - (x - v.x0) * f, y0: y - (y - v.y0) * f, w: v.w * f, h: v.h * f }; this.moved = true;
    this.apply(true);
  }
  hook() {
    const svg = this.svg;
    svg.addEventListener("wheel", (e) => { e.preventDefault(); this.zoom(Math.exp(Math.max(-1, Math.min(1, e.deltaY * 0.002))), this.world(e)); }, { passive: false });
    svg.addEventListener("dblclick", (e) => { e.preventDefault(); this.fit(); });
    let drag = null;
    svg.addEventListener("pointerdown", (e) => { if (e.button !== 0) return; drag = { x: e.clientX, y: e.clientY, vb: { ...this.vb }, moved: false }; });
    svg.addEventListener("pointermove", (e) => {
      if (!drag) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      if (!drag.moved && Math.hypot(dx, dy) < 3) return;
      if (!drag.moved) { drag.moved = true; svg.setPointerCapture(e.pointerId); svg.classList.add("panning"); }
      const u = this.upp();
      this.vb = { ...drag.vb, x0: drag.vb.x0 - dx * u, y0: drag.vb.y0 + dy * u }; this.moved = true;
      this.apply(false);
    });
    const end = (e) => { if (drag && drag.moved) { svg.classList.remove("panning"); svg.addEventListener("click", (c) => c.stopPropagation(), { capture: true, once: true }); } drag = null; };
    svg.addEventListener("pointerup", end); svg.addEventListener("pointercancel", end);
  }
  setLabel(text) { // edits the text node in place (no node created per step)
    if (text === this.label) return;
    this.label = text;
    if (this.labelNode) { if (this.labelNode.firstChild) this.labelNode.firstChild.data = text; else this.labelNode.textContent = text; }
  }
  drawHud() {
    const v = this.vb, u = this.upp(), [cw, ch] = this.size(), hud = this.hud;
    hud.setAttribute("transform", `translate(${v.x0},${-(v.y0 + v.h)}) scale(${u})`);
    hud.textContent = "";
    // the step or time, top left
    this.labelNode = sv("text", { x: 8, y: 16, class: "hudlabel", "data-testid": "hud-label" }, hud);
    this.labelNode.textContent = this.label;
    // scale bar, bottom left: a round length of about 80 px, in world units
    const L = niceLength(80 * u), px = L / u;
    sv("path", { class: "scalebar", d: `M10,${ch - 14} v4 h${px} v-4` }, hud);
    sv("text", { x: 10 + px / 2, y: ch - 18, "text-anchor": "middle", class: "hudsmall", "data-testid": "scale-bar" }, hud).textContent = `${fmt(L)}${this.unit ? " " + this.unit : ""}`;
    // legend, top right
    if (this.legend.length) {
      const w = 128, x = cw - w - 8, lh = 15;
      sv("rect", { x, y: 6, width: w, height: this.legend.length * lh + 8, class: "legendbox" }, hud);
      this.legend.forEach((item, i) => {
        const y = 14 + i * lh, cx = x + 12;
        if (item.draw) item.draw(hud, cx, y + 2);
        sv("text", { x: x + 26, y: y + 6, class: "hudsmall" }, hud).textContent = item.label;
      });
    }
  }
}
// a chart (the derivation's word lengths, a study's strip plot): pan (drag), zoom (wheel) and fit
// (double-click, the fit button) along its data axes ("x" or "xy"), as a WorldView does for a
// drawing; the marks are drawn again from the visible domain on each change, so points and text
// keep their size in pixels; the plot area is clipped. ``draw(view)`` fills ``view.marks`` with
// ``view.X`` / ``view.Y`` (data to chart units); a click that ends a drag is swallowed.
let chartIds = 0;
class ChartView {
  constructor(box, { W, H, plot, domain, axes = "xy", draw, title }) {
    this.W = W; this.H = H; this.plot = plot; this.home = { x: [...domain.x], y: [...domain.y] }; this.axes = axes; this.drawMarks = draw;
    this.svg = sv("svg", { viewBox: `0 0 ${W} ${H}`, class: "viewsvg", "data-title": title }, box);
    sv("rect", { x: 0, y: 0, width: W, height: H, fill: "#fff" }, this.svg);
    const id = `clip${++chartIds}`;
    sv("rect", { x: plot.x0, y: plot.y0, width: plot.x1 - plot.x0, height: plot.y1 - plot.y0 }, sv("clipPath", { id }, sv("defs", {}, this.svg)));
    this.fixed = sv("g", {}, this.svg); // titles and labels outside the plot area (drawn once)
    this.axis = sv("g", {}, this.svg); // ticks, drawn with the marks
    this.marks = sv("g", { "clip-path": `url(#${id})` }, this.svg);
    box.append(el("button", { class: "fitbtn top", title: "fit the chart (or double-click it)", text: "fit", onclick: () => this.fit() }));
    this.fit();
    this.hook();
  }
  X(v) { const p = this.plot, [a, b] = this.dom.x; return p.x0 + ((v - a) / (b - a)) * (p.x1 - p.x0); }
  Y(v) { const p = this.plot, [a, b] = this.dom.y; return p.y1 - ((v - a) / (b - a)) * (p.y1 - p.y0); }
  fit() { this.dom = { x: [...this.home.x], y: [...this.home.y] }; this.moved = false; this.redraw(); }
  redraw() { this.marks.textContent = ""; this.axis.textContent = ""; this.drawMarks(this); }
  at(ev) { // the chart point (chart units) under a pointer event
    const r = this.svg.getBoundingClientRect(), k = Math.min(r.width / this.W, r.height / this.H);
    return [(ev.clientX - r.left - (r.width - this.W * k) / 2) / k, (ev.clientY - r.top - (r.height - this.H * k) / 2) / k, k];
  }
  zoom(f, ev) {
    const [cx, cy] = this.at(ev), p = this.plot, d = this.dom;
    const ax = d.x[0] + ((cx - p.x0) / (p.x1 - p.x0)) * (d.x[1] - d.x[0]);
    this.dom.x = [ax - (ax - d.x[0]) * f, ax + (d.x[1] - ax) * f];
    if (this.axes === "xy") { const ay = d.y[0] + ((p.y1 - cy) / (p.y1 - p.y0)) * (d.y[1] - d.y[0]); this.dom.y = [ay - (ay - d.y[0]) * f, ay + (d.y[1] - ay) * f]; }
    this.moved = true; this.redraw();
  }
  hook() {
    const svg = this.svg;
    svg.addEventListener("wheel", (e) => { e.preventDefault(); this.zoom(Math.exp(Math.max(-1, Math.min(1, e.deltaY * 0.002))), e); }, { passive: false });
    svg.addEventListener("dblclick", (e) => { e.preventDefault(); this.fit(); });
    let drag = null;
    svg.addEventListener("pointerdown", (e) => { if (e.button !== 0) return; drag = { x: e.clientX, y: e.clientY, dom: { x: [...this.dom.x], y: [...this.dom.y] }, moved: false }; });
    svg.addEventListener("pointermove", (e) => {
      if (!drag) return;
      const k = this.at(e)[2], dx = (e.clientX - drag.x) / k, dy = (e.clientY - drag.y) / k;
      if (!drag.moved && Math.hypot(dx * k, dy * k) < 3) return;
      if (!drag.moved) { drag.moved = true; svg.setPointerCapture(e.pointerId); svg.classList.add("panning"); }
      const p = this.plot, d = drag.dom, ux = (d.x[1] - d.x[0]) / (p.x1 - p.x0), uy = (d.y[1] - d.y[0]) / (p.y1 - p.y0);
      this.dom.x = [d.x[0] - dx * ux, d.x[1] - dx * ux];
      if (this.axes === "xy") this.dom.y = [d.y[0] + dy * uy, d.y[1] + dy * uy];
      this.moved = true; this.redraw();
    });
    const end = () => { if (drag && drag.moved) { svg.classList.remove("panning"); svg.addEventListener("click", (c) => c.stopPropagation(), { capture: true, once: true }); } drag = null; };
    svg.addEventListener("pointerup", end); svg.addEventListener("pointercancel", end);
  }
}
// legend entries: drawn in pixels
const LEG = {
  free: { label: "free mass", draw: (g, x, y) => sv("circle", { class: "mass free", cx: x, cy: y, r: MASS_PX }, g) },
  input: { label: "input (on the arm)", draw: (g, x, y) => sv("rect", { class: "mass input", x: x - MASS_PX, y: y - MASS_PX, width: 2 * MASS_PX, height: 2 * MASS_PX }, g) },
  anchor: { label: "anchor", draw: (g, x, y) => sv("path", { class: "mass anchor", d: `M${x - 5},${y + 4} L${x + 5},${y + 4} L${x},${y - 5} Z` }, g) },
  spring: { label: "spring", draw: (g, x, y) => sv("line", { class: "spring", x1: x - 8, y1: y, x2: x + 8, y2: y }, g) },
  pruned: { label: "pruned (not in the network)", draw: (g, x, y) => sv("line", { class: "spring", x1: x - 8, y1: y, x2: x + 8, y2: y, "stroke-dasharray": "4 3" }, g) },
  made: { label: "made by this instruction", draw: (g, x, y) => sv("line", { class: "spring new", x1: x - 8, y1: y, x2: x + 8, y2: y }, g) },
  ring: { label: "ring searched", draw: (g, x, y) => sv("circle", { class: "ring", cx: x, cy: y, r: 6 }, g) },
  turtle: { label: "interpreter, heading", draw: (g, x, y) => sv("path", { class: "turtle", d: `M${x + 8},${y} L${x - 4},${y - 5} L${x - 4},${y + 5} Z` }, g) },
  arm: { label: "arm", draw: (g, x, y) => sv("line", { class: "arm", x1: x - 8, y1: y, x2: x + 8, y2: y }, g) },
  target: { label: "target path", draw: (g, x, y) => sv("line", { class: "target", x1: x - 8, y1: y, x2: x + 8, y2: y }, g) },
  trail: { label: "effector path", draw: (g, x, y) => sv("line", { class: "trail", x1: x - 8, y1: y, x2: x + 8, y2: y }, g) },
  stretched: { label: "stretched +15 %", draw: (g, x, y) => sv("line", { class: "spring", x1: x - 8, y1: y, x2: x + 8, y2: y, style: `stroke:${strainColor(0.15)}` }, g) },
  compressed: { label: "compressed −15 %", draw: (g, x, y) => sv("line", { class: "spring", x1: x - 8, y1: y, x2: x + 8, y2: y, style: `stroke:${strainColor(-0.15)}` }, g) },
  blow: { label: "blow (force on masses)", draw: (g, x, y) => sv("line", { class: "blowarrow", x1: x - 8, y1: y, x2: x + 8, y2: y }, g) },
};
function armPoints(arm, angles) {
  const [l1, l2] = arm.segments, [sx, sy] = arm.shoulder, t1 = angles[0], t12 = angles[0] + angles[1];
  const ex = sx + l1 * Math.cos(t1), ey = sy + l1 * Math.sin(t1);
  return [[sx, sy], [ex, ey], [ex + l2 * Math.cos(t12), ey + l2 * Math.sin(t12)]];
}
function drawArm(g, arm, angles) {
  const p = armPoints(arm, angles);
  return sv("polyline", { class: "arm", points: p.map((q) => q.join(",")).join(" ") }, g);
}
function drawRegion(g, region) {
  if (!region) return;
  if (region.shape === "disc") sv("circle", { class: "region", cx: region.center[0], cy: region.center[1], r: region.radius }, g);
  else sv("rect", { class: "region", x: region.min[0], y: region.min[1], width: region.max[0] - region.min[0], height: region.max[1] - region.min[1] }, g);
}
// a mass: {node, kind, x, y}; placeMass sets its geometry for radius r (world units)
function placeMass(m, r) {
  const { node, kind, x, y } = m;
  if (kind === 0) { node.setAttribute("cx", x); node.setAttribute("cy", y); node.setAttribute("r", r); }
  else if (kind === 1) { node.setAttribute("x", x - r); node.setAttribute("y", y - r); node.setAttribute("width", 2 * r); node.setAttribute("height", 2 * r); }
  else node.setAttribute("d", `M${x - r * 1.2},${y - r} L${x + r * 1.2},${y - r} L${x},${y + r * 1.3} Z`);
}
function massShape(view, kind, x, y) {
  const tag = kind === 0 ? "circle" : kind === 1 ? "rect" : "path";
  const node = sv(tag, { class: `mass ${["free", "input", "anchor"][kind]}` }, view.masses || view.g);
  const m = { node, kind, x, y };
  placeMass(m, view.radius()); view.sized.push(m);
  return node;
}
const KIND = { free: 0, input: 1, anchor: 2 };
function currentBefore(g, k) { // the current mass before event k
  if (k > 0) return g.events[k - 1].current;
  const ev = g.events[0]; if (!ev) return 0;
  let best = 0, bd = Infinity;
  g.trace.positions.slice(0, g.nFixed).forEach((p, i) => { const d = Math.hypot(p[0] - ev.before[0], p[1] - ev.before[1]); if (d < bd) { bd = d; best = i; } });
  return best;
}
// The growth scene is built once per growth: every spring and mass of the finished trace, each
// shown from the instruction that made it; a step shows or hides only what that instruction made
// and moves the ring and the interpreter (O(1) nodes touched per step, none created).
function buildGrowScene(g) {
  const pos = g.trace.positions, net = g.grown.network;
  const angles = net.arm ? net.arm.angles_deg.map((a) => (a * Math.PI) / 180) : null;
  const b = worldBox(pos.concat(net.arm ? armPoints(net.arm, angles) : []), null, 2);
  const legend = [LEG.input, LEG.anchor, LEG.free, LEG.spring, LEG.pruned, LEG.made, LEG.ring, LEG.turtle];
  const view = new WorldView($("#g-figure"), b, "growth", { legend, unit: "m" });
  const w = view.g;
  drawRegion(w, g.region);
  if (net.arm) drawArm(w, net.arm, angles);
  const springLayer = sv("g", {}, w); view.masses = sv("g", {}, w);
  const springIndex = new Map(g.trace.springs.map((s, i) => [s[0] + "," + s[1], i]));
  const springs = g.trace.springs.map((s, bi) => {
    const a = pos[s[0]], c = pos[s[1]];
    const line = sv("line", { class: "spring", x1: a[0], y1: a[1], x2: c[0], y2: c[1], "data-spring": bi, "stroke-dasharray": g.trace.spring_index[bi] < 0 ? "4 3" : null }, springLayer);
    hookInspect(line, () => springInfo(g.grown, g.trace.spring_index[bi], bi, g));
    return line;
  });
  const masses = pos.map((p, m) => {
    const shape = massShape(view, g.trace.kinds[m], p[0], p[1]);
    if (g.trace.network_index[m] < 0) shape.setAttribute("opacity", "0.4");
    shape.setAttribute("data-mass", m);
    hookInspect(shape, () => massInfo(g.grown, g.trace.network_index[m], m, g));
    return shape;
  });
  // what each instruction made (nodes), and how many instructions show each node
  const made = (g.events || []).map((ev) => [...(ev.new_mass !== null ? [masses[ev.new_mass]] : []), ...ev.new_springs.map((s) => springs[springIndex.get(s[0] + "," + s[1])]).filter(Boolean)]);
  const count = new Map();
  const overlay = sv("g", { class: "overlay" }, w); // transparent to the pointer
  const ring = sv("path", { class: "ring", d: "" }, overlay);
  const turtle = sv("path", { class: "turtle", d: "", "data-testid": "turtle" }, overlay);
  const skip = sv("path", { class: "skipmark", d: "" }, overlay);
  const sc = { g, view, springs, masses, made, count, ring, turtle, skip, k: -1, hot: [], rows: null, curRow: null };
  if (g.events) {
    // start: only the fixed masses (inputs, anchors) and nothing made
    for (const nodes of made) for (const n of nodes) n.style.display = "none";
    sc.k = 0;
  }
  view.onscale.push(() => placeInterpreter(sc));
  return sc;
}
function showMade(sc, i, on) {
  for (const n of sc.made[i]) {
    const c = (sc.count.get(n) || 0) + (on ? 1 : -1);
    sc.count.set(n, c); n.style.display = c > 0 ? "" : "none";
  }
}
function placeInterpreter(sc) {
  const g = sc.g, k = sc.k, E = g.events ? g.events.length : 0;
  sc.ring.setAttribute("d", ""); sc.turtle.setAttribute("d", ""); sc.skip.setAttribute("d", "");
  if (!g.events || E === 0 || k >= E) return;
  const pos = g.trace.positions, r = sc.view.radius();
  const ev = g.events[Math.max(0, k - 1)], shown = k > 0 ? ev : null;
  if (shown && shown.ring) {
    const sym = shown.module.split("(")[0], ins = (g.instructions || {})[sym] || {};
    let c = shown.before;
    if (shown.op === "spring" && ins.mode !== "ring") c = pos[currentBefore(g, k - 1)] || c;
    const b = sc.view.bounds, r2 = shown.ring[1] === null ? 2 * Math.max(b.w, b.h) : shown.ring[1];
    sc.ring.setAttribute("d", ringPath(c[0], c[1], shown.ring[0], r2));
  }
  const at = k > 0 ? ev.after : g.events[0].before, hd = ((k > 0 ? ev.heading_after : g.events[0].heading_before) * Math.PI) / 180;
  const L = r * 4.2, W = r * 2;
  const tip = [at[0] + L * Math.cos(hd), at[1] + L * Math.sin(hd)];
  const l = [at[0] - W * Math.sin(hd), at[1] + W * Math.cos(hd)], rr = [at[0] + W * Math.sin(hd), at[1] - W * Math.cos(hd)];
  sc.turtle.setAttribute("d", `M${tip} L${l} L${rr} Z`);
  if (shown && shown.skipped) { const q = r * 2.5; sc.skip.setAttribute("d", `M${at[0] - q},${at[1] - q} L${at[0] + q},${at[1] + q} M${at[0] - q},${at[1] + q} L${at[0] + q},${at[1] - q}`); }
}
function drawGrow() {
  const g = S.grow; if (!g) return;
  let sc = S.growScene;
  if (!sc || sc.g !== g || !sc.view.svg.isConnected) sc = S.growScene = buildGrowScene(g);
  const E = g.events ? g.events.length : 0, k = Math.max(0, Math.min(S.gstep, E));
  if (g.events) {
    if (k > sc.k) for (let i = sc.k; i < k; i++) showMade(sc, i, true);
    else for (let i = sc.k - 1; i >= k; i--) showMade(sc, i, false);
    for (const n of sc.hot) n.classList.remove("new");
    sc.hot = k > 0 && k < E ? sc.made[k - 1] : [];
    for (const n of sc.hot) n.classList.add("new");
    // the instruction list: only the rows between the old and the new step change
    const rows = $("#g-events").children;
    const lo = Math.min(sc.k, k), hi = Math.max(sc.k, k);
    for (let i = lo; i < hi && i < rows.length; i++) rows[i].classList.toggle("future", i >= k);
    if (sc.curRow) sc.curRow.classList.remove("cur");
    sc.curRow = k > 0 ? rows[k - 1] : null;
    if (sc.curRow) { // kept in sight (rows are one line each: no scrollIntoView, which costs a layout pass)
      sc.curRow.classList.add("cur");
      const box = $("#g-events"), h = sc.rowHeight || (sc.rowHeight = sc.curRow.offsetHeight || 16), top = (k - 1) * h;
      if (top < box.scrollTop || top + h > box.scrollTop + box.clientHeight) box.scrollTop = Math.max(0, top - box.clientHeight / 2);
    }
  }
  sc.k = k;
  placeInterpreter(sc);
  const finished = k >= E;
  const skipped = g.events ? countSkipped(g, k) : 0;
  $("#g-step").value = k;
  const ev = g.events && k > 0 ? g.events[k - 1] : null;
  const label = g.events ? `instruction ${k} / ${E}${ev ? ` · ${ev.module} (${ev.op})${ev.skipped ? " skipped" : ""}` : ""}${skipped ? ` · ${skipped} skipped` : ""}` : `${g.n_events} instructions: too many to animate, finished network shown`;
  $("#g-label").textContent = label;
  sc.view.setLabel(g.events ? `instruction ${k} / ${E}${ev ? ` · ${ev.module}` : ""}` : "finished network");
  $("#g-stats").textContent = finished ? `finished network (${g.seed_label})\n${g.grown.stats_text}` : "";
  if (S.sel) reselect();
  else if (ev) showInspect(instructionInfo(ev, k));
  else $("#g-inspect").innerHTML = "<em>Hover or click a mass or spring.</em>";
}
function countSkipped(g, k) { // skipped instructions among the first k (prefix sums, once)
  if (!g.skippedPrefix) { g.skippedPrefix = [0]; g.events.forEach((e, i) => g.skippedPrefix.push(g.skippedPrefix[i] + (e.skipped ? 1 : 0))); }
  return g.skippedPrefix[k];
}
function instructionInfo(ev, k = ev.index + 1) { // k: instructions done (numbered from 1)
  const p = (q) => `(${fmt(q[0], 4)}, ${fmt(q[1], 4)})`;
  const rows = [["position", `${p(ev.before)} → ${p(ev.after)}`], ["heading", `${fmt(ev.heading_before, 4)}° → ${fmt(ev.heading_after, 4)}°`], ["current mass", ev.current]];
  if (ev.ring) rows.push(["ring", `${fmt(ev.ring[0])} .. ${ev.ring[1] === null ? "∞" : fmt(ev.ring[1])}`]);
  if (ev.new_mass !== null) rows.push(["made mass", ev.new_mass]);
  if (ev.new_springs.length) rows.push(["made springs", ev.new_springs.map((s) => s.join("–")).join(", ")]);
  if (ev.skipped) rows.push(["skipped", ev.skipped]);
  return { title: `instruction ${k}: ${ev.module} (${ev.op})`, rows, skipped: !!ev.skipped };
}
function ringPath(cx, cy, r1, r2) {
  const c = (r) => `M${cx + r},${cy} A${r},${r} 0 1,0 ${cx - r},${cy} A${r},${r} 0 1,0 ${cx + r},${cy} Z`;
  return c(r2) + (r1 > 0 ? " " + c(r1) : "");
}
function renderEvents() {
  const g = S.grow, box = $("#g-events"); box.innerHTML = "";
  if (!g.events) { box.append(el("div", { text: `${g.n_events} instructions (not listed)` })); return; }
  const frag = document.createDocumentFragment();
  g.events.forEach((ev, i) => {
    let what = ev.op;
    if (ev.skipped) what = `skipped: ${ev.skipped}`;
    else if (ev.new_mass !== null) what = `mass ${ev.new_mass}` + (ev.new_springs.length ? `, spring ${ev.new_springs.map((s) => s.join("–")).join(", ")}` : "");
    else if (ev.new_springs.length) what = `spring ${ev.new_springs.map((s) => s.join("–")).join(", ")}`;
    else if (ev.op === "jump") what = `jump to mass ${ev.current}`;
    frag.append(el("div", { "data-i": i, class: ev.skipped ? "skip" : "", title: ev.skipped || "", text: `${String(i + 1).padStart(4)} ${ev.module.padEnd(4)} ${what}`, onclick: () => { S.gstep = i + 1; stopGrowPlay(); drawGrow(); saveHash(); } }));
  });
  box.append(frag);
}
// hover / select a mass or spring
function hookInspect(node, info) {
  node.addEventListener("mouseenter", () => { if (!S.sel) showInspect(info()); node.classList.add("hot"); });
  node.addEventListener("mouseleave", () => {
    if (!S.sel) { const g = S.grow, ev = g && g.events && S.gstep > 0 && S.gstep <= g.events.length ? g.events[S.gstep - 1] : null; if (ev) showInspect(instructionInfo(ev)); else $("#g-inspect").innerHTML = "<em>Hover or click a mass or spring.</em>"; }
    if (!S.sel || S.sel.node !== node) node.classList.remove("hot");
  });
  node.addEventListener("click", (e) => {
    e.stopPropagation();
    if (S.sel && S.sel.node) S.sel.node.classList.remove("hot");
    S.sel = { node, info, key: node.getAttribute("data-spring") !== null ? "s" + node.getAttribute("data-spring") : "m" + node.getAttribute("data-mass"), svg: node.ownerSVGElement };
    node.classList.add("hot"); showInspect(info());
  });
}
function reselect() {
  const sel = S.sel, fig = $("#g-figure");
  const attr = sel.key[0] === "s" ? `[data-spring="${sel.key.slice(1)}"]` : `[data-mass="${sel.key.slice(1)}"]`;
  const node = fig.querySelector(attr);
  if (node && sel.svg && !fig.contains(sel.svg)) { S.sel.node = node; S.sel.svg = node.ownerSVGElement; node.classList.add("hot"); }
}
document.addEventListener("click", (e) => { if (S.sel && e.target.closest && e.target.closest("svg") && !e.target.closest(".spring,.mass")) { S.sel.node.classList.remove("hot"); S.sel = null; } });
function showInspect(rows) {
  const box = $("#g-inspect"); box.innerHTML = "";
  box.append(el("strong", { text: rows.title }));
  box.append(el("table", {}, ...rows.rows.map(([k, v]) => el("tr", { class: k === "skipped" ? "skiprow" : "" }, el("td", { class: "l", text: k }), el("td", { text: v })))));
}
function springInfo(payload, netIndex, builderIndex, g) {
  const net = payload.network;
  if (netIndex === undefined || netIndex === null || netIndex < 0) return { title: `spring ${builderIndex} (pruned)`, rows: [] };
  const s = net.springs[netIndex], a = net.masses[s.a], b = net.masses[s.b];
  const len = Math.hypot(a.x - b.x, a.y - b.y);
  const rows = [["masses", `${s.a} – ${s.b}`], ["rest_length", fmt(s.rest_length, 4)], ["k1", fmt(s.k1, 4)], ["k3", fmt(s.k3, 4)], ["d1", fmt(s.d1, 4)], ["d3", fmt(s.d3, 4)], ["length", fmt(len, 4)]];
  if (g && builderIndex !== null) { const ev = g.events && g.events.find((e) => e.new_springs.some((p) => p[0] === g.trace.springs[builderIndex][0] && p[1] === g.trace.springs[builderIndex][1])); if (ev) rows.push(["made by", `instruction ${ev.index + 1} (${ev.module})`]); }
  return { title: `spring ${netIndex}`, rows };
}
function massInfo(payload, netIndex, builderIndex, g) {
  const net = payload.network;
  if (netIndex === undefined || netIndex === null || netIndex < 0) return { title: `mass ${builderIndex} (pruned: never attached)`, rows: [] };
  const m = net.masses[netIndex];
  const degree = net.springs.filter((s) => s.a === netIndex || s.b === netIndex).length;
  const rows = [["id", m.id], ["kind", m.kind], ["x", fmt(m.x, 4)], ["y", fmt(m.y, 4)], ["m", fmt(m.m)], ["springs", degree]];
  if (m.kind === "input") rows.push(["segment", m.segment], ["at", m.at], ["offset", m.offset]);
  if (g && builderIndex !== null && g.events) { const ev = g.events.find((e) => e.new_mass === builderIndex); if (ev) rows.push(["made by", `instruction ${ev.index + 1} (${ev.module})`]); }
  return { title: `mass ${netIndex}`, rows };
}
function drawNetwork(box, payload, title, region) {
  const net = payload.network;
  const pts = net.masses.map((m) => [m.x, m.y]);
  const b = worldBox(pts.concat(net.arm ? armPoints(net.arm, net.arm.angles_deg.map((a) => (a * Math.PI) / 180)) : []), null, 2);
  const view = new WorldView(box, b, title, { legend: [LEG.input, LEG.anchor, LEG.free, LEG.spring], unit: "m" });
  view.setLabel(title);
  const w = view.g;
  drawRegion(w, region);
  if (net.arm) drawArm(w, net.arm, net.arm.angles_deg.map((a) => (a * Math.PI) / 180));
  net.springs.forEach((s, i) => { const a = net.masses[s.a], c = net.masses[s.b]; hookInspect(sv("line", { class: "spring", x1: a.x, y1: a.y, x2: c.x, y2: c.y, "data-spring": i }, w), () => springInfo(payload, i, null, null)); });
  net.masses.forEach((m, i) => { const sh = massShape(view, KIND[m.kind], m.x, m.y); sh.setAttribute("data-mass", i); hookInspect(sh, () => massInfo(payload, i, null, null)); });
  return view;
}
function statLine(st) {
  return `${st.masses.total} masses, ${st.springs.total} springs · median length ${fmt(st.length.median)} · mean degree ${fmt(st.degree.all.mean)} · crossings ${st.crossings}`;
}
function renderBaselines() {
  const row = $("#g-baseline-row"), g = S.grow;
  row.hidden = !(g && g.baselines);
  row.innerHTML = "";
  if (!g || !g.baselines) return;
  const items = [["grown", g.grown], ["delaunay", g.baselines.delaunay], ["uniform", g.baselines.uniform]];
  for (const [name, p] of items) {
    const fig = el("div", { class: "figure", "data-baseline": name });
    const col = el("div", {}, el("h4", { text: name === "grown" ? `grown (${g.seed_label})` : `${name} --like grown (seed ${g.baselines.seed})` }), fig);
    row.append(col);
    if (p.error) { fig.append(el("div", { class: "errtext", text: p.error })); continue; }
    drawNetwork(fig, p, name, g.region);
    col.append(el("div", { class: "info", text: statLine(p.stats) }));
  }
}
$("#g-step").addEventListener("input", (e) => { S.gstep = +e.target.value; stopGrowPlay(); drawGrow(); saveHash(); });
$("#g-first").addEventListener("click", () => { S.gstep = 0; drawGrow(); saveHash(); });
$("#g-prev").addEventListener("click", () => { S.gstep = Math.max(0, S.gstep - 1); stopGrowPlay(); drawGrow(); saveHash(); });
$("#g-next").addEventListener("click", () => { if (S.grow && S.grow.events) { S.gstep = Math.min(S.grow.events.length, S.gstep + 1); drawGrow(); saveHash(); } });
$("#g-last").addEventListener("click", () => { if (S.grow && S.grow.events) { S.gstep = S.grow.events.length; stopGrowPlay(); drawGrow(); saveHash(); } });
$("#g-baselines").addEventListener("change", () => runGrow());
$("#g-bseed").addEventListener("change", () => { if ($("#g-baselines").checked) runGrow(); });
let gTimer = null;
function stopGrowPlay() { if (gTimer) { clearInterval(gTimer); gTimer = null; } $("#g-play").textContent = "play"; }
$("#g-play").addEventListener("click", () => {
  if (gTimer) { stopGrowPlay(); return; }
  const g = S.grow; if (!g || !g.events) return;
  if (S.gstep >= g.events.length) S.gstep = 0;
  $("#g-play").textContent = "pause";
  gTimer = setInterval(() => {
    if (!S.grow || S.gstep >= S.grow.events.length) { stopGrowPlay(); return; }
    S.gstep++; drawGrow();
  }, 1000 / +$("#g-speed").value);
});
$("#g-speed").addEventListener("change", () => { if (gTimer) { stopGrowPlay(); $("#g-play").click(); } });

// ------------------------------------------------------------------------------------ run
const PHASES = ["grow", "learn and run", "metrics", "figures", "animation", "report", "positions"];
// runJob: the tab's current run job id ("" while its POST is on its way, null when none);
// runKey: what the last run started here was asked to compute (an auto-run after an edit starts
// only when that changed, so a run the user just started or cancelled is not started again)
let runJob = null, runKey = null, runSeq = 0, runCancel = false, runPlay = null, runPlot = null;
function defaultOut() {
  const d = new Date(), p = (n) => String(n).padStart(2, "0");
  const stem = baseName(S.source).replace(/\.toml$/, "");
  return `runs/studio-${stem}-${d.getFullYear()}${p(d.getMonth() + 1)}${p(d.getDate())}-${p(d.getHours())}${p(d.getMinutes())}${p(d.getSeconds())}`;
}
// the Run button toggles: a click while a run starts or runs cancels it (a click before the
// job's id is known cancels it as soon as it is); an auto-run (auto = true) supersedes the
// running one only when the text or settings changed since it was started
async function startRun(auto = false) {
  const body = docBody({ out: $("#r-save").checked ? $("#r-out").value.trim() : null, gif: $("#r-gif").checked, task: chosenTask() });
  const key = JSON.stringify({ ...body, out: body.out === null ? null : "" });
  if (auto && key === runKey) return;
  if (!auto && runJob !== null) { if (runJob) api(`/api/jobs/${runJob}/cancel`, {}); else runCancel = true; return; }
  const mine = ++runSeq;
  runKey = key; runJob = ""; runCancel = false; setRunButton(true);
  const prog = $("#r-progress"); prog.innerHTML = ""; $("#r-note").textContent = "";
  const r = await api("/api/run", body);
  if (mine !== runSeq) return; // a newer start of this tab took over (the server superseded this one)
  if (!r.ok) { runJob = null; setRunButton(false); showErrors(prog, r.data.errors); return; }
  const id = r.data.job;
  runJob = id;
  if (runCancel) api(`/api/jobs/${id}/cancel`, {});
  const started = performance.now();
  const seen = [];
  const es = new EventSource(`/api/jobs/${id}/events`);
  es.onmessage = async (m) => {
    const ev = JSON.parse(m.data);
    if (runJob !== id) { es.close(); return; } // superseded by a newer run of this tab
    if (ev.type === "progress") {
      seen.push(ev);
      prog.innerHTML = "";
      // each phase with its duration (the next phase's start minus its own), the total at the end;
      // the time before the first phase (building and checking the experiment) is "prepare"
      const phases = seen[0].t > 0.005 ? [{ phase: "prepare", t: 0 }, ...seen] : seen;
      phases.forEach((p, i) => {
        const next = phases[i + 1], text = p.phase === "done" ? `✓ done in ${p.t.toFixed(2)} s` : next ? `${p.phase} ${(next.t - p.t).toFixed(2)} s` : `${p.phase}…`;
        prog.append(el("span", { class: "ph " + (!next && p.phase !== "done" ? "now" : "done"), "data-phase": p.phase, text }));
      });
    } else if (ev.type === "state") {
      prog.append(el("span", { class: "ph now", text: "starting" }));
    } else if (ev.type === "end") {
      es.close(); runJob = null; setRunButton(false);
      if (ev.state === "done") {
        const res = await api(`/api/jobs/${id}/result`);
        if (res.ok) { res.data.live = true; if (res.data.path) S.opened = res.data.path; showRun(res.data); $("#r-out").value = defaultOut(); }
        prog.append(el("span", { class: "ph done", text: `(${((performance.now() - started) / 1000).toFixed(1)} s)` }));
        markStale("run", null);
      } else if (ev.state === "cancelled") { prog.append(el("span", { class: "ph err", text: `cancelled: ${ev.reason || "cancelled"}` })); if (S.run) markStale("run", `the last run was ${ev.reason || "cancelled"}; this is the one before`); }
      else { prog.append(...(ev.errors || []).map((e) => el("div", { class: "errtext", text: (e.line ? `line ${e.line}: ` : "") + e.message }))); if (S.run) markStale("run", "the last run failed (see above); this is the one before"); }
    }
  };
  es.onerror = () => { if (runJob !== id) es.close(); };
}
// the task selector: the registry's single-run tasks and the example studies' instances of them
// (GET /api/tasks; the server reads lmorph.tasks, the page keeps no list of names)
let TASKS = [];
function fillTasks(list) {
  TASKS = list; const sel = $("#r-task"), groups = new Map();
  list.forEach((t, i) => { const k = t.source || "registered tasks (lmorph tasks)"; if (!groups.has(k)) groups.set(k, []); groups.get(k).push([t, i]); });
  for (const [k, items] of groups) {
    const og = el("optgroup", { label: k });
    for (const [t, i] of items) og.append(el("option", { value: String(i), text: t.name === t.kind ? t.name : `${t.name} (${t.kind})`, title: `${t.description}${Object.keys(t.config).length ? "; " + JSON.stringify(t.config) : "; the experiment as it is"}` }));
    sel.append(og);
  }
}
function chooseTask(task) {
  const same = (t) => task && t.name === task.name && t.kind === task.kind && JSON.stringify(t.config) === JSON.stringify(task.config);
  const i = TASKS.findIndex(same);
  $("#r-task").value = i < 0 ? "" : String(i);
  if (task && i < 0) toast(`task ${task.name} is not offered by this studio: the file's experiment is run`, true);
}
$("#r-task").addEventListener("change", () => saveHash());
function chosenTask() { const v = $("#r-task").value; if (v === "") return null; const t = TASKS[+v]; return { kind: t.kind, name: t.name, config: t.config }; }
function setRunButton(running) { const b = $("#r-run"); b.textContent = running ? "Cancel run" : "Run experiment"; b.classList.toggle("running", running); }
$("#r-run").addEventListener("click", () => startRun());
$("#r-save").addEventListener("change", () => { $("#r-out").disabled = !$("#r-save").checked; });
// the task a run is (named in its note and on its drawing; a reopened run folder's meta.json
// names it), or null for the file's own experiment
function taskText(task) { return task ? `task ${task.name}${task.name === task.kind ? "" : ` (${task.kind})`}` : null; }
function showRun(data, { frame = 0, switchTab = true } = {}) {
  stopRunPlay();
  S.run = data; S.runFrame = Math.max(0, Math.min(frame, data.frames.time.length - 1));
  const n = data.frames.time.length;
  $("#r-frame").max = Math.max(0, n - 1); $("#r-frame").value = S.runFrame;
  $("#r-note").textContent = [taskText(data.task), data.path ? `run directory: ${data.path}` : "not saved", data.note].filter(Boolean).join(" · ");
  if (switchTab) setTab("run");
  renderMetrics(data); drawErrorPlot(data); buildRunScene(data); drawRunFrame(); saveHash();
}
function buildRunScene(d) {
  const box = $("#r-figure");
  const net = d.network, pos0 = net.masses.map((m) => [m.x, m.y]);
  const eff = d.frames.effector || [];
  const b = worldBox(pos0.concat(d.target_path, eff.filter((_, i) => i % 10 === 0), [d.arm.shoulder]), null, 2);
  const legend = [LEG.input, LEG.anchor, LEG.free, LEG.stretched, LEG.compressed, LEG.target, LEG.trail, LEG.blow];
  const view = new WorldView(box, b, "run", { legend, unit: "m" });
  const w = view.g;
  sv("polygon", { class: "target", points: d.target_path.map((p) => p.join(",")).join(" ") }, w);
  const trail = sv("polyline", { class: "trail", points: "" }, w);
  const arm = sv("polyline", { class: "arm", points: "" }, w);
  const springs = net.springs.map((s, k) => { const ln = sv("line", { class: "spring", "data-spring": k }, w); hookRunSpring(ln, k); return ln; });
  view.masses = sv("g", {}, w);
  const masses = net.masses.map((m) => massShape(view, 0, m.x, m.y));
  masses.forEach((node, k) => node.setAttribute("class", `mass ${net.masses[k].kind}`));
  const blow = sv("g", { class: "overlay" }, w);
  const rest = net.springs.map((s) => s.rest_length);
  const inputs = net.masses.map((m, i) => [m, i]).filter(([m]) => m.kind === "input");
  S.scene = { view, trail, arm, springs, masses, blow, rest, inputs, pos0, sel: null };
}
function strainColor(e) {
  const t = Math.max(-1, Math.min(1, e / 0.15));
  if (t >= 0) return `rgb(${Math.round(140 + 115 * t)},${Math.round(140 - 110 * t)},${Math.round(140 - 110 * t)})`;
  return `rgb(${Math.round(140 + 110 * t)},${Math.round(140 + 20 * t)},${Math.round(140 - 100 * t)})`;
}
function attach(arm, angles, m) {
  const [sx, sy] = arm.shoulder, [l1, l2] = arm.segments;
  const phi = m.segment === 0 ? angles[0] : angles[0] + angles[1];
  const base = m.segment === 0 ? [sx, sy] : [sx + l1 * Math.cos(angles[0]), sy + l1 * Math.sin(angles[0])];
  const L = (m.segment === 0 ? l1 : l2) * m.at;
  return [base[0] + L * Math.cos(phi) - m.offset * Math.sin(phi), base[1] + L * Math.sin(phi) + m.offset * Math.cos(phi)];
}
function phaseAt(d, t) { const t1 = d.schedule.fade_time || 0; return t < 0 ? "guided" : t < t1 ? "fade" : "free"; }
function framePositions(d, i) {
  if (d.frames.positions) return d.frames.positions[i];
  const sc = S.scene, angles = d.frames.angles ? d.frames.angles[i] : d.arm.angles_deg.map((a) => (a * Math.PI) / 180);
  const pos = sc.pos0.slice(); for (const [m, k] of sc.inputs) pos[k] = attach(d.arm, angles, m);
  return pos;
}
function drawRunFrame() {
  const d = S.run, sc = S.scene; if (!d || !sc) return;
  const i = Math.min(S.runFrame, d.frames.time.length - 1); if (i < 0) return;
  const t = d.frames.time[i];
  const angles = d.frames.angles ? d.frames.angles[i] : d.arm.angles_deg.map((a) => (a * Math.PI) / 180);
  sc.arm.setAttribute("points", armPoints(d.arm, angles).map((q) => q.join(",")).join(" "));
  const pos = framePositions(d, i);
  d.network.springs.forEach((s, k) => {
    const a = pos[s.a], b = pos[s.b], L = Math.hypot(a[0] - b[0], a[1] - b[1]), ln = sc.springs[k];
    ln.setAttribute("x1", a[0]); ln.setAttribute("y1", a[1]); ln.setAttribute("x2", b[0]); ln.setAttribute("y2", b[1]);
    ln.style.stroke = strainColor((L - sc.rest[k]) / sc.rest[k]);
  });
  pos.forEach((p, k) => { const m = sc.view.sized[k]; m.x = p[0]; m.y = p[1]; sc.masses[k].setAttribute("cx", p[0]); sc.masses[k].setAttribute("cy", p[1]); });
  if (d.frames.effector) {
    const lo = Math.max(0, i - 600);
    sc.trail.setAttribute("points", d.frames.effector.slice(lo, i + 1).map((p) => p.join(",")).join(" "));
  }
  sc.blow.textContent = "";
  const active = (d.blows || []).find((bl) => t >= bl.start && t <= bl.start + bl.duration);
  if (active) {
    const f = active.force, n = Math.hypot(f[0], f[1]) || 1, L = sc.view.radius() * 6;
    d.network.masses.forEach((m, k) => { if (m.kind === "free") { const p = pos[k]; sv("line", { class: "blowarrow", x1: p[0] - (L * f[0]) / n, y1: p[1] - (L * f[1]) / n, x2: p[0], y2: p[1] }, sc.blow); } });
  }
  sc.view.setLabel(`t = ${t.toFixed(2)} s (${phaseAt(d, t)})` + (active ? ` · blow ${active.force.join(", ")} N for ${active.duration} s` : "") + (d.task ? ` · ${taskText(d.task)}` : ""));
  $("#r-frame").value = i;
  $("#r-time").textContent = `t = ${t.toFixed(2)} s · ${phaseAt(d, t)} · frame ${i + 1}/${d.frames.time.length}`;
  moveCursor(t);
  if (sc.sel !== null) showRunSpring(sc.sel);
}
// hover or click a spring of the run: its strain now and its length over time
function hookRunSpring(node, k) {
  node.addEventListener("mouseenter", () => { node.classList.add("hot"); if (S.scene.sel === null) showRunSpring(k); });
  node.addEventListener("mouseleave", () => { if (S.scene.sel !== k) node.classList.remove("hot"); if (S.scene.sel === null) $("#r-inspect").innerHTML = "<em>Hover or click a spring: its strain and its length over time.</em>"; });
  node.addEventListener("click", (e) => {
    e.stopPropagation();
    const sc = S.scene; if (sc.sel !== null && sc.springs[sc.sel]) sc.springs[sc.sel].classList.remove("hot");
    sc.sel = sc.sel === k ? null : k; if (sc.sel !== null) node.classList.add("hot");
    showRunSpring(k);
  });
}
function springLengths(d, k) {
  const s = d.network.springs[k], out = [];
  for (let i = 0; i < d.frames.time.length; i++) { const p = framePositions(d, i), a = p[s.a], b = p[s.b]; out.push(Math.hypot(a[0] - b[0], a[1] - b[1])); }
  return out;
}
function showRunSpring(k) {
  const d = S.run, sc = S.scene, box = $("#r-inspect"); if (!d) return;
  const s = d.network.springs[k], i = Math.min(S.runFrame, d.frames.time.length - 1);
  if (!sc.lengths || sc.lengths.k !== k || sc.lengths.positions !== d.frames.positions) sc.lengths = { k, positions: d.frames.positions, v: springLengths(d, k) };
  const L = sc.lengths.v, now = L[i], strain = (now - s.rest_length) / s.rest_length;
  box.innerHTML = "";
  box.append(el("strong", { text: `spring ${k}${sc.sel === k ? " (selected)" : ""}` }));
  box.append(el("table", {}, ...[["masses", `${s.a} – ${s.b}`], ["rest length", `${fmt(s.rest_length, 4)} m`], ["length now", `${fmt(now, 4)} m`], ["strain now", `${(strain * 100).toFixed(2)} %`], ["k1, k3", `${fmt(s.k1)}, ${fmt(s.k3)}`], ["d1, d3", `${fmt(s.d1)}, ${fmt(s.d3)}`]].map(([a, b]) => el("tr", {}, el("td", { class: "l", text: a }), el("td", { text: b })))));
  if (!d.frames.positions) { box.append(el("div", { class: "info", text: "free masses not known yet (replaying): lengths shown for the network at rest" })); }
  // its length over time, the rest length dashed, the current time marked
  const W = 240, H = 70, t = d.frames.time, lo = Math.min(...L, s.rest_length), hi = Math.max(...L, s.rest_length) + 1e-12;
  const x = (tv) => 30 + ((tv - t[0]) / (t[t.length - 1] - t[0] || 1)) * (W - 36), y = (v) => H - 14 - ((v - lo) / (hi - lo)) * (H - 22);
  const svg = sv("svg", { viewBox: `0 0 ${W} ${H}`, class: "spark", "data-testid": "spring-length" });
  sv("polyline", { class: "sparkline", points: L.map((v, j) => `${x(t[j]).toFixed(1)},${y(v).toFixed(1)}`).join(" ") }, svg);
  sv("line", { class: "sparkrest", x1: 30, x2: W - 6, y1: y(s.rest_length), y2: y(s.rest_length) }, svg);
  sv("line", { class: "sparknow", x1: x(t[i]), x2: x(t[i]), y1: 4, y2: H - 14 }, svg);
  sv("text", { x: 0, y: 10, class: "sparktext" }, svg).textContent = fmt(hi, 3);
  sv("text", { x: 0, y: H - 14, class: "sparktext" }, svg).textContent = fmt(lo, 3);
  sv("text", { x: 30, y: H - 2, class: "sparktext" }, svg).textContent = `length (m) over t = ${fmt(t[0])} .. ${fmt(t[t.length - 1])} s`;
  box.append(svg);
}
function stopRunPlay() { if (runPlay) { cancelAnimationFrame(runPlay.raf); runPlay = null; saveHash(); } $("#r-play").textContent = "play"; }
$("#r-play").addEventListener("click", () => {
  const d = S.run; if (!d) return;
  if (runPlay) { stopRunPlay(); return; }
  if (S.runFrame >= d.frames.time.length - 1) S.runFrame = 0;
  $("#r-play").textContent = "pause";
  const t0 = d.frames.time[S.runFrame];
  runPlay = { wall: performance.now(), t0, raf: 0 };
  const step = (now) => {
    if (!runPlay) return;
    const simT = runPlay.t0 + ((now - runPlay.wall) / 1000) * +$("#r-speed").value;
    const times = d.frames.time;
    let i = S.runFrame; while (i < times.length - 1 && times[i + 1] <= simT) i++;
    S.runFrame = i; drawRunFrame();
    if (i >= times.length - 1) { stopRunPlay(); return; }
    runPlay.raf = requestAnimationFrame(step);
  };
  runPlay.raf = requestAnimationFrame(step);
});
$("#r-speed").addEventListener("change", () => { if (runPlay) { runPlay.wall = performance.now(); runPlay.t0 = S.run.frames.time[S.runFrame]; } });
$("#r-frame").addEventListener("input", (e) => { S.runFrame = +e.target.value; if (runPlay) { runPlay.wall = performance.now(); runPlay.t0 = S.run.frames.time[S.runFrame]; } drawRunFrame(); saveHash(); });
function drawErrorPlot(d) {
  const box = $("#r-error"); box.innerHTML = ""; runPlot = null;
  if (!d.error || !d.error.time || !window.uPlot) return;
  const sched = d.schedule || {}, blows = d.blows || [];
  const shade = (u) => {
    const ctx = u.ctx, top = u.bbox.top, h = u.bbox.height;
    const band = (a, b, color) => { const x0 = u.valToPos(a, "x", true), x1 = u.valToPos(b, "x", true); ctx.fillStyle = color; ctx.fillRect(x0, top, x1 - x0, h); };
    ctx.save();
    band(u.scales.x.min, 0, "rgba(120,144,156,.10)");
    band(0, sched.fade_time || 0, "rgba(255,193,7,.15)");
    for (const b of blows) band(b.start, b.start + Math.max(b.duration, 0.05), "rgba(198,40,40,.45)");
    ctx.restore();
  };
  const width = Math.max(300, box.clientWidth - 4); S.errorPlotWidth = box.clientWidth;
  runPlot = new uPlot({
    width, height: 190, title: "error over time (log; below 1e-6 drawn at 1e-6) · guided | fade | free; blows in red",
    scales: { x: { time: false }, y: { distr: 3 } },
    axes: [{ label: "t (s), 0 = start of the fade" }, { label: "error", size: 60, values: (u, vals) => vals.map((v) => (v === null ? "" : v >= 0.01 && v < 1e4 ? String(+v.toPrecision(2)) : v.toExponential(0))) }],
    series: [{}, { label: "shape error", stroke: "#c62828", width: 1 }, { label: "phase error", stroke: "#7e57c2", width: 1 }],
    hooks: { drawClear: [shade] },
  }, [d.error.time, d.error.shape.map((v) => Math.max(v, CLAMP)), d.error.phase.map((v) => Math.max(v, CLAMP))], box);
  const line = el("div", { class: "cursorline" }); box.append(line); S.cursorLine = line;
}
function moveCursor(t) {
  if (!runPlot || !S.cursorLine) return;
  const x = runPlot.valToPos(t, "x") + runPlot.over.offsetLeft;
  S.cursorLine.style.left = `${x}px`; S.cursorLine.style.top = `${runPlot.over.offsetTop}px`; S.cursorLine.style.height = `${runPlot.over.clientHeight}px`;
}
function renderMetrics(d) {
  const box = $("#r-metrics"); box.innerHTML = "";
  const m = d.metrics || {};
  const lost = m.lost_control;
  box.append(el("div", { class: "verdict " + (lost ? "lost" : "held"), text: lost ? "control LOST" : m.success === false ? "control held, a blow not recovered in time" : "control held" }));
  const rows = [];
  if (d.summary) for (const [k, v] of d.summary) rows.push([k, v]);
  else {
    if (m.network) rows.push(["network", `${m.network.masses} masses, ${m.network.springs} springs`]);
    if (m.trajectory) rows.push(["trajectory", `${m.trajectory.kind}, scale ${m.trajectory.scale}, period ${m.trajectory.period} s`]);
    if (m.training) rows.push(["training NRMSE", (m.training.nrmse || []).map((v) => fmt(v)).join(", ")]);
    if (m.lost_control_reason) rows.push(["lost", m.lost_control_reason]);
  }
  if (m.seed !== undefined) rows.push(["seed", String(m.seed)]);
  box.append(el("table", {}, ...rows.map(([k, v]) => el("tr", {}, el("td", { class: "l", text: k }), el("td", { class: "l", text: v })))));
  if (m.cycles && m.cycles.length) {
    box.append(el("h4", { text: "cycles" }));
    box.append(el("table", {}, el("tr", {}, ...["#", "phase", "rmse", "max err", "drift"].map((h) => el("th", { text: h }))),
      ...m.cycles.map((c) => el("tr", {}, el("td", { text: c.index }), el("td", { class: "l", text: c.phase }), el("td", { text: fmt(c.rmse) }), el("td", { text: fmt(c.max_error) }), el("td", { text: fmt(c.drift) })))));
  }
  if (m.blows && m.blows.length) {
    box.append(el("h4", { text: "blows" }));
    box.append(el("table", {}, el("tr", {}, ...["t (s)", "force (N)", "for (s)", "recovery (s)"].map((h) => el("th", { text: h }))),
      ...m.blows.map((b) => el("tr", {}, el("td", { text: fmt(b.start) }), el("td", { text: b.force.join(", ") }), el("td", { text: fmt(b.duration) }), el("td", { text: b.recovery_time === null ? "never" : fmt(b.recovery_time) })))));
  }
}

// ------------------------------------------------------------------------------------ results
let listSeq = 0, openSeq = 0; // an older listing or opening answered late is dropped
async function listResults(path) {
  const seq = ++listSeq;
  const r = await api(`/api/files?path=${encodeURIComponent(path)}`);
  if (seq !== listSeq) return;
  if (!r.ok) { toast(r.data.errors[0].message, true); return; }
  S.resultsPath = r.data.path; $("#f-path").textContent = "/" + r.data.path;
  const box = $("#f-list"); box.innerHTML = "";
  for (const e of r.data.entries) {
    const row = el("div", { class: e.type, "data-path": e.path, text: e.name }, e.kind ? el("span", { class: "kind", text: e.kind }) : null);
    row.addEventListener("click", () => { if (e.kind) openResult(e.path); else if (e.type === "dir") listResults(e.path); else if (/\.toml$/.test(e.name)) openFile(e.path); });
    box.append(row);
  }
  $("#f-up").disabled = r.data.parent === null; $("#f-up").onclick = () => r.data.parent !== null && listResults(r.data.parent);
}
$("#f-refresh").addEventListener("click", () => listResults(S.resultsPath));
async function openResult(path, { frame = 0, switchTab = true } = {}) {
  const seq = ++openSeq;
  const r = await api(`/api/open?path=${encodeURIComponent(path)}`);
  if (seq !== openSeq) return;
  const box = $("#f-detail");
  if (!r.ok) { showErrors(box, r.data.errors); return; }
  S.opened = path; saveHash();
  S.resultShown = r.data.kind !== "run";
  if (r.data.kind === "run") { await showRunDir(r.data, { frame, switchTab }); return; }
  if (switchTab) setTab("results");
  if (r.data.kind === "study") showStudy(r.data);
  else showEvolution(r.data);
}
async function showRunDir(data, opts = {}) {
  data.live = false; showRun(data, opts);
  const head = [taskText(data.task), `run directory ${data.path} (${(data.meta && data.meta.status) || "?"})`].filter(Boolean).join(" · ");
  $("#r-note").textContent = `${head} · replaying the masses' positions…`;
  const r = await api("/api/replay", { path: data.path });
  if (!r.ok) { $("#r-note").textContent = r.data.errors[0].message; return; }
  const es = new EventSource(`/api/jobs/${r.data.job}/events`);
  es.onmessage = async (m) => {
    const ev = JSON.parse(m.data); if (ev.type !== "end") return;
    es.close();
    if (ev.state !== "done") { $("#r-note").textContent = `${head} · replay ${ev.state}`; return; }
    const res = await api(`/api/jobs/${r.data.job}/result`);
    if (res.ok && S.run === data) {
      if (res.data.positions) data.frames.positions = res.data.positions;
      $("#r-note").textContent = head + (res.data.note ? ` · ${res.data.note}` : " · masses replayed (same end-effector path bit for bit)");
      drawRunFrame();
    }
  };
}
function rateCell(x) { return x && x.n !== undefined && x.rate !== undefined ? `${fmt(x.rate, 2)} (${x.k}/${x.n}) [${fmt(x.ci[0], 2)}, ${fmt(x.ci[1], 2)}]` : "–"; }
function showStudy(d) {
  const box = $("#f-detail"); box.innerHTML = "";
  box.append(el("h3", { text: `study ${d.study.name || d.path}` }));
  box.append(el("div", { class: "info", text: `${d.rows.length} rows${d.bad_rows ? `, ${d.bad_rows} unreadable` : ""} · ${d.path}` }));
  const sum = d.summary;
  if (sum && sum.families) {
    // the rate metrics the summary has (declared by the study's tasks: lmorph tasks)
    const metrics = [];
    for (const fams of Object.values(sum.families)) for (const s of Object.values(fams)) for (const [k, x] of Object.entries(s)) if (x && x.rate !== undefined && x.ci && !metrics.includes(k)) metrics.push(k);
    const t = el("table", {}, el("tr", {}, el("th", { class: "l", text: "variant / family" }), ...metrics.map((m) => el("th", { text: m })), el("th", { text: "free_rel_rmse median" })));
    for (const [v, fams] of Object.entries(sum.families)) for (const [f, s] of Object.entries(fams)) t.append(el("tr", {}, el("td", { class: "l", text: `${v} / ${f}` }), ...metrics.map((m) => el("td", { text: rateCell(s[m]) })), el("td", { text: fmt(s.free_rel_rmse && s.free_rel_rmse.median) })));
    box.append(el("h4", { text: "rates (95 % Wilson intervals)" }), t);
    const tab = d.task_table;
    if (tab) {
      // tasks × groups, coloured by rate as report.html's table (the colours come from the server)
      const tt = el("table", { "data-testid": "task-table" }, el("tr", {}, el("th", { class: "l", text: "task" }), ...tab.groups.map((g) => el("th", { text: g }))));
      const cell = (x) => x ? el("td", { style: `background:${x.background};color:${x.colour}`, "data-rate": String(x.rate), text: `${x.k}/${x.n} = ${fmt(x.rate, 3)} [${fmt(x.low, 3)}, ${fmt(x.high, 3)}]` }) : el("td", { text: "–" });
      for (const r of tab.rows) tt.append(el("tr", {}, el("td", { class: "l", text: r.task }), ...r.cells.map(cell)));
      box.append(el("h4", { text: "task success per group (95 % Wilson intervals; colour: the rate)" }), tt);
      if (tab.comparisons.length) {
        const ct = el("table", { "data-testid": "task-comparisons" }, el("tr", {}, ...["task", "metric", "group", "against", "test", "effect [95 % CI]", "p", "p (Holm)", "favours"].map((h) => el("th", { text: h }))));
        for (const c of tab.comparisons) ct.append(el("tr", {}, ...[c.task, c.metric, c.group, c.against, c.test, c.effect].map((v) => el("td", { class: "l", text: fmt(v) })), el("td", { text: fmt(c.p) }), el("td", { text: fmt(c.p_holm) }), el("td", { class: "l", text: fmt(c.favours) })));
        box.append(el("h4", { text: "per-task comparisons (paired against the random partner; contrasts unpaired; Holm per task)" }), el("div", { class: "tablebox" }, ct));
      }
    }
  } else box.append(el("div", { class: "errtext", text: "no summary.json (the study has not finished)" }));
  if (sum && sum.comparisons && sum.comparisons.length) {
    const t = el("table", {}, el("tr", {}, ...["variant", "metric", "grown vs", "test", "p", "p_holm", "difference", "favours"].map((h) => el("th", { text: h }))));
    for (const c of sum.comparisons) t.append(el("tr", {}, el("td", { class: "l", text: c.variant }), el("td", { class: "l", text: c.metric }), el("td", { class: "l", text: c.grown_vs }), el("td", { class: "l", text: c.test }), el("td", { text: fmt(c.p) }), el("td", { text: fmt(c.p_holm) }), el("td", { text: fmt(c.difference ?? c.delta) }), el("td", { class: "l", text: c.favours })));
    box.append(el("h4", { text: "grown against random" }), t);
  }
  // strip plot of one metric per family (pan and zoom along the metric's axis)
  const metric = "free_rel_rmse";
  const fams = [...new Set(d.rows.map((r) => `${r.variant}/${r.family}`))];
  if (fams.length) {
    const W = 520, H = 40 + 28 * fams.length, vals = d.rows.map((r) => r[metric]).filter((v) => typeof v === "number" && v > 0);
    if (vals.length) {
      const lo = Math.log10(Math.min(...vals)), hi = Math.log10(Math.max(...vals)) + 1e-9, pad = Math.max(0.05 * (hi - lo), 0.05);
      const fig = el("div", { class: "figure" });
      box.append(el("h4", { text: "per network" }), fig);
      const view = new ChartView(fig, {
        W, H, title: "study", axes: "x", plot: { x0: 130, y0: 24, x1: W - 24, y1: H - 14 },
        domain: { x: [lo - pad, hi + pad], y: [0, 1] },
        draw: (v) => {
          // decades (and 2, 5 between them when few are in view) along the top
          const [a, b] = v.dom.x, ticks = [];
          for (let k = Math.floor(a); k <= Math.ceil(b); k++) for (const m of b - a < 2 ? [1, 2, 5] : [1]) { const t = k + Math.log10(m); if (t >= a && t <= b) ticks.push(t); }
          for (const t of ticks) { sv("line", { x1: v.X(t), x2: v.X(t), y1: 24, y2: H - 14, stroke: "#eee" }, v.marks); sv("text", { x: v.X(t), y: 32, "text-anchor": "middle", class: "hudsmall" }, v.axis).textContent = fmt(10 ** t, 2); }
          fams.forEach((f, j) => {
            const y = 48 + j * 28;
            d.rows.forEach((r, k) => {
              if (`${r.variant}/${r.family}` !== f) return;
              const val = r[metric];
              // a fixed jitter per row (the golden ratio's multiples): the same plot every time
              if (typeof val === "number" && val > 0) sv("circle", { cx: v.X(Math.log10(val)), cy: y + (((k * 0.618034) % 1) - 0.5) * 10, r: 3, fill: r.success ? "#2e7d32" : "#e53935", opacity: 0.7 }, v.marks).append(Object.assign(document.createElementNS(SVGNS, "title"), { textContent: `${r.task}: ${val}` }));
              else sv("text", { x: W - 14, y: y + 4, fill: "#e53935" }, v.axis).textContent = "✕";
            });
          });
        },
      });
      sv("text", { x: 6, y: 16 }, view.fixed).textContent = `${metric} (log scale; ✕ = failed run)`;
      fams.forEach((f, j) => { sv("text", { x: 6, y: 52 + j * 28 }, view.fixed).textContent = f; });
    }
  }
  const t = el("table", {}, el("tr", {}, ...["task", "seed", "masses", "springs", "success", "free_rel_rmse", "worst_recovery", ""].map((h) => el("th", { text: h }))));
  for (const r of d.rows.slice(0, 300)) {
    const btn = r.family === "grown" ? el("button", { text: "edit", title: "open this network's experiment (the variant with this seed) in the editor", onclick: () => openStudyRow(d.path, r) }) : null;
    t.append(el("tr", {}, el("td", { class: "l", text: r.task }), el("td", { text: String(r.seed) }), el("td", { text: fmt(r.masses) }), el("td", { text: fmt(r.springs) }), el("td", { text: String(r.success) }), el("td", { text: fmt(r.free_rel_rmse) }), el("td", { text: fmt(r.worst_recovery) }), el("td", {}, btn)));
  }
  box.append(el("h4", { text: `rows${d.rows.length > 300 ? " (first 300)" : ""}` }), t);
}
async function openStudyRow(path, row) {
  const r = await api("/api/study/experiment", { path, variant: row.variant, seed: row.seed });
  if (!r.ok) { toast(r.data.errors[0].message, true); return; }
  loadDoc(r.data.text, null, null); S.source = r.data.source; $("#docname").textContent = r.data.source + " (unsaved)"; changed(); setTab("grow");
}
function showEvolution(d) {
  const box = $("#f-detail"); box.innerHTML = "";
  box.append(el("h3", { text: `evolution ${d.path}` }));
  if (d.missing.length) box.append(el("div", { class: "info", text: `not (yet) in the folder: ${d.missing.join(", ")}` }));
  const s = d.summary;
  if (s && typeof s === "object") {
    const rows = [["generations", s.generations], ["evaluations", s.evaluations ?? d.evaluations]];
    if (s.best && typeof s.best === "object") {
      for (const [k, v] of Object.entries(s.best)) {
        if (k === "text" || k === "genome") continue;
        if (v && typeof v === "object" && !Array.isArray(v)) rows.push([`best ${k}`, Object.entries(v).map(([a, b]) => `${a} ${fmt(b)}`).join(", ")]);
        else if (typeof v !== "object" || v === null) rows.push([`best ${k}`, v]);
      }
    }
    box.append(el("table", {}, ...rows.map(([k, v]) => el("tr", {}, el("td", { class: "l", text: k }), el("td", { class: "l", text: fmt(v) })))));
  }
  if (d.best_experiment) box.append(el("p", {}, el("button", { class: "primary", text: "open best/experiment.toml in the editor", onclick: () => openFile(d.best_experiment) })));
  if (d.curve.length && window.uPlot) {
    const fig = el("div", { class: "plot" }); box.append(el("h4", { text: "fitness over generations" }), fig);
    new uPlot({ width: Math.max(320, Math.min(720, box.clientWidth - 10)), height: 220, scales: { x: { time: false } }, series: [{ label: "generation" }, { label: "best", stroke: "#2e7d32" }, { label: "median", stroke: "#1b6ac9" }, { label: "worst", stroke: "#bbb" }] },
      [d.curve.map((c) => c.generation), d.curve.map((c) => c.best), d.curve.map((c) => c.median), d.curve.map((c) => c.worst)], fig);
  }
  if (d.best_rows.length) {
    const t = el("table", {}, el("tr", {}, ...["generation", "score", "fitness", "genome", ""].map((k) => el("th", { text: k }))));
    for (const r of d.best_rows) {
      const g = r.genome && typeof r.genome === "object" ? r.genome : null;
      const rules = g && Array.isArray(g.rules) ? `${g.axiom ?? ""} : ` + g.rules.map((x) => (Array.isArray(x) ? `${x[0]} -> ${x[1]}` : String(x))).join("; ") : String(r.genome ?? "");
      const fit = r.fitness && typeof r.fitness === "object" ? Object.entries(r.fitness).map(([k, v]) => `${k} ${fmt(v)}`).join(", ") : fmt(r.fitness);
      const edit = typeof r.text === "string" ? el("button", { text: "edit", title: "open this genome (a growth file) in the editor", onclick: () => { loadDoc(r.text, null, null); S.source = `${d.path}/${r.key || "genome"}.toml`; $("#docname").textContent = S.source + " (unsaved)"; changed(); setTab("grow"); } }) : null;
      t.append(el("tr", {}, el("td", { text: fmt(r.generation) }), el("td", { text: fmt(r.score ?? null) }), el("td", { class: "l", text: fit }), el("td", { class: "l mono", text: rules.slice(0, 160) }), el("td", {}, edit)));
    }
    box.append(el("h4", { text: "best evaluations" }), t);
  }
}

// ------------------------------------------------------------------------------------ export
// An export is what the view shows: each drawing cloned with its computed style written on every
// element (no classes or CSS variables needed: the file stands alone), hidden elements left out,
// the HUD (legend, scale bar, step or time) as shown; the Grow view adds the baselines when they
// are shown, the Run view the error plot (drawn from its data, same bands and clamp).
const STYLE_PROPS = ["fill", "fill-opacity", "fill-rule", "stroke", "stroke-width", "stroke-dasharray", "stroke-linecap", "stroke-linejoin", "stroke-opacity", "opacity", "font-family", "font-size", "font-weight", "paint-order", "vector-effect"];
function inlined(src) {
  const dst = src.cloneNode(false);
  if (src.nodeType !== 1) return dst;
  const cs = getComputedStyle(src);
  if (cs.display === "none" || cs.visibility === "hidden") return null;
  if (src.tagName.toLowerCase() !== "svg" || src.ownerSVGElement) {
    let st = "";
    for (const p of STYLE_PROPS) { const v = cs.getPropertyValue(p); if (v && v !== "normal") st += `${p}:${v};`; }
    dst.setAttribute("style", st);
  }
  for (const kid of src.childNodes) { const c = inlined(kid); if (c) dst.appendChild(c); }
  return dst;
}
function standalone(svg) { // an inlined clone with its pixel size
  const r = svg.getBoundingClientRect(), c = inlined(svg);
  c.setAttribute("width", Math.round(r.width)); c.setAttribute("height", Math.round(r.height));
  if (!c.getAttribute("viewBox")) c.setAttribute("viewBox", `0 0 ${r.width} ${r.height}`);
  return { node: c, w: Math.round(r.width), h: Math.round(r.height) };
}
function compose(parts, title) { // parts: [{node, w, h, caption}] stacked in rows (row: list)
  const rows = parts.map((row) => (Array.isArray(row) ? row : [row]));
  const W = Math.max(...rows.map((row) => row.reduce((a, p) => a + p.w + 8, -8)));
  const out = document.createElementNS(SVGNS, "svg");
  out.setAttribute("xmlns", SVGNS);
  let y = 0;
  const text = (x, yy, s, size = 13) => { const t = document.createElementNS(SVGNS, "text"); t.setAttribute("x", x); t.setAttribute("y", yy); t.setAttribute("style", `font-family:DejaVu Sans,sans-serif;font-size:${size}px;fill:#222`); t.textContent = s; out.append(t); };
  const bg = document.createElementNS(SVGNS, "rect"); out.append(bg);
  if (title) { text(4, 15, title); y = 22; }
  for (const row of rows) {
    let x = 0, hmax = 0;
    for (const p of row) {
      if (p.caption) text(x + 4, y + 13, p.caption, 12);
      const off = p.caption ? 18 : 0;
      p.node.setAttribute("x", x); p.node.setAttribute("y", y + off); out.append(p.node);
      x += p.w + 8; hmax = Math.max(hmax, p.h + off);
    }
    y += hmax + 8;
  }
  out.setAttribute("width", W); out.setAttribute("height", y); out.setAttribute("viewBox", `0 0 ${W} ${y}`);
  bg.setAttribute("width", W); bg.setAttribute("height", y); bg.setAttribute("fill", "#ffffff");
  return { svg: out, w: W, h: y };
}
function exportFigure() {
  const view = document.querySelector(".view.active");
  const main = view && view.querySelector(".figure svg.viewsvg");
  if (!main) return null;
  const title = `${S.source} · ${S.tab}` + (S.seedLabel ? ` · ${S.seedLabel}` : "");
  const parts = [standalone(main)];
  if (S.tab === "grow" && !$("#g-baseline-row").hidden) {
    parts.push([...document.querySelectorAll("#g-baseline-row [data-baseline]")].map((f) => { const s = f.querySelector("svg"); if (!s) return null; const p = standalone(s); p.caption = f.previousElementSibling ? f.previousElementSibling.textContent : f.dataset.baseline; p.w = Math.round(p.w); return p; }).filter(Boolean));
  }
  if (S.tab === "run" && S.run && S.run.error && S.run.error.time) parts.push(errorPlotSvg(S.run, Math.max(400, parts[0].w)));
  return compose(parts, title);
}
function svgText(c) { return '<?xml version="1.0" encoding="UTF-8"?>\n' + new XMLSerializer().serializeToString(c.svg); }
function viewName() { return `${baseName(S.source).replace(/\.toml$/, "")}-${S.tab}`; }
function toPng(c, done) {
  const img = new Image(), k = 2;
  img.onload = () => {
    const cv = el("canvas", { width: c.w * k, height: c.h * k }), ctx = cv.getContext("2d");
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, cv.width, cv.height); ctx.drawImage(img, 0, 0, cv.width, cv.height);
    cv.toBlob(done, "image/png");
  };
  img.src = URL.createObjectURL(new Blob([svgText(c)], { type: "image/svg+xml" }));
}
$("#x-svg").addEventListener("click", () => { const c = exportFigure(); if (!c) return toast("this view has no drawing", true); download(`${viewName()}.svg`, svgText(c), "image/svg+xml"); });
$("#x-png").addEventListener("click", () => { const c = exportFigure(); if (!c) return toast("this view has no drawing", true); toPng(c, (b) => download(`${viewName()}.png`, b, "image/png")); });
window.studioExport = () => { const c = exportFigure(); return c ? svgText(c) : null; };
// the error plot as SVG, from its data: log scale, the clamp said, phases and blows shaded
function errorPlotSvg(d, W) {
  const H = 220, L = 62, R = 10, T = 24, B = 34, e = d.error, t = e.time;
  const svg = document.createElementNS(SVGNS, "svg"); svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
  const put = (tag, attrs, txt) => { const n = document.createElementNS(SVGNS, tag); for (const [k, v] of Object.entries(attrs)) n.setAttribute(k, v); if (txt !== undefined) n.textContent = txt; svg.append(n); return n; };
  const vals = [...e.shape, ...e.phase].map((v) => Math.max(v, CLAMP));
  const lo = Math.floor(Math.log10(Math.min(...vals))), hi = Math.ceil(Math.log10(Math.max(...vals)) + 1e-9);
  const t0 = t[0], t1 = t[t.length - 1];
  const X = (v) => L + ((v - t0) / (t1 - t0 || 1)) * (W - L - R), Y = (v) => T + (1 - (Math.log10(Math.max(v, CLAMP)) - lo) / (hi - lo || 1)) * (H - T - B);
  put("rect", { x: 0, y: 0, width: W, height: H, fill: "#ffffff" });
  const band = (a, b, fill) => put("rect", { x: X(Math.max(a, t0)), y: T, width: Math.max(0, X(Math.min(b, t1)) - X(Math.max(a, t0))), height: H - T - B, fill });
  band(t0, 0, "rgba(120,144,156,0.10)"); band(0, (d.schedule || {}).fade_time || 0, "rgba(255,193,7,0.15)");
  for (const bl of d.blows || []) band(bl.start, bl.start + Math.max(bl.duration, 0.05), "rgba(198,40,40,0.45)");
  for (let p = lo; p <= hi; p++) { put("line", { x1: L, x2: W - R, y1: Y(10 ** p), y2: Y(10 ** p), stroke: "#e0e0e0" }); put("text", { x: L - 4, y: Y(10 ** p) + 4, "text-anchor": "end", style: "font:10px sans-serif;fill:#444" }, `1e${p}`); }
  const line = (ys, color) => put("polyline", { points: ys.map((v, i) => `${X(t[i]).toFixed(1)},${Y(v).toFixed(1)}`).join(" "), fill: "none", stroke: color, "stroke-width": 1 });
  line(e.shape, "#c62828"); line(e.phase, "#7e57c2");
  const now = X(d.frames.time[Math.min(S.runFrame, d.frames.time.length - 1)]);
  put("line", { x1: now, x2: now, y1: T, y2: H - B, stroke: "#222", "stroke-dasharray": "3 2" });
  put("text", { x: L, y: 14, style: "font:12px sans-serif;fill:#222" }, `error over time (log; values below ${CLAMP.toExponential(0)} drawn at ${CLAMP.toExponential(0)}) · guided | fade | free; blows red`);
  put("text", { x: (L + W) / 2, y: H - 6, "text-anchor": "middle", style: "font:11px sans-serif;fill:#222" }, "t (s), 0 = start of the fade");
  for (let s = Math.ceil(t0); s <= t1; s += Math.max(1, Math.round((t1 - t0) / 10))) put("text", { x: X(s), y: H - B + 12, "text-anchor": "middle", style: "font:10px sans-serif;fill:#444" }, String(s));
  put("line", { x1: W - 150, x2: W - 135, y1: 34, y2: 34, stroke: "#c62828" }); put("text", { x: W - 130, y: 37, style: "font:10px sans-serif" }, "shape error (m)");
  put("line", { x1: W - 150, x2: W - 135, y1: 48, y2: 48, stroke: "#7e57c2" }); put("text", { x: W - 130, y: 51, style: "font:10px sans-serif" }, "phase error (m)");
  return { node: svg, w: W, h: H, caption: "" };
}
$("#x-net").addEventListener("click", async () => {
  if (!S.grow) { await runGrow(); }
  if (!S.grow) return toast("nothing grown (see the Grow view)", true);
  download("network.json", S.grow.grown.file, "application/json");
});
$("#x-toml").addEventListener("click", () => download(baseName(S.source), code.value, "application/toml"));
$("#x-resolved").addEventListener("click", async () => {
  const r = await api("/api/resolved", docBody());
  if (!r.ok) return toast(r.data.errors.map((e) => e.message).join("\n"), true);
  download(baseName(S.source).replace(/\.toml$/, "") + "-resolved.toml", r.data.text, "application/toml");
});
$("#x-link").addEventListener("click", async () => {
  await saveHashNow();
  const url = location.href;
  try { await navigator.clipboard.writeText(url); toast("link copied"); } catch (e) { prompt("the link to this view", url); }
});

// ------------------------------------------------------------------------------------ URL state
async function deflate(text) {
  const s = new Blob([text]).stream().pipeThrough(new CompressionStream("deflate-raw"));
  const buf = new Uint8Array(await new Response(s).arrayBuffer());
  let bin = ""; for (const b of buf) bin += String.fromCharCode(b);
  return btoa(bin).replace(/\+/g, "-").replace(/\//g, "_").replace(/=+$/, "");
}
async function inflate(b64) {
  const bin = atob(b64.replace(/-/g, "+").replace(/_/g, "/"));
  const buf = Uint8Array.from(bin, (c) => c.charCodeAt(0));
  const s = new Blob([buf]).stream().pipeThrough(new DecompressionStream("deflate-raw"));
  return await new Response(s).text();
}
async function saveHashNow() {
  if (S.restoring) return;
  const state = { v: 1, path: S.path, source: S.source, text: code.value, seed: seedValue(), tab: S.tab, dstep: S.dstep, gstep: S.gstep, frame: S.runFrame, base: $("#g-baselines").checked, opened: S.opened || null, task: chosenTask() };
  history.replaceState(null, "", "#s=" + (await deflate(JSON.stringify(state))));
}
const saveHash = debounce(saveHashNow, 400);
async function restoreHash() {
  const m = /#s=([A-Za-z0-9_-]+)/.exec(location.hash); if (!m) return false;
  let st; try { st = JSON.parse(await inflate(m[1])); } catch (e) { toast("the link's state cannot be read", true); return false; }
  S.restoring = true; S.tabChosen = false;
  S.path = st.path || null; S.source = st.source || st.path || "untitled.toml";
  S.saved = null;
  if (st.path) { const r = await api(`/api/file?path=${encodeURIComponent(st.path)}`); if (r.ok) S.saved = r.data.text; }
  $("#docname").textContent = S.source; setText(st.text || "");
  $("#seed").value = st.seed ?? ""; $("#g-baselines").checked = !!st.base;
  S.dstep = st.dstep || 0; S.gstep = st.gstep || 0;
  chooseTask(st.task || null);
  markSaved(); $("#r-out").value = defaultOut();
  validate();
  const tab = ["derive", "grow", "run", "results"].includes(st.tab) ? st.tab : "derive";
  setTab(tab);
  if (tab === "derive") await runDerive(); else if (tab === "grow") await runGrow();
  // an opened folder is loaded where it belongs, and the saved tab stays the one shown
  if (st.opened) await openResult(st.opened, { frame: st.frame || 0, switchTab: false });
  S.restoring = false;
  // the saved tab again, unless the user chose another while the folder was loading
  if (S.tabChosen) saveHash(); else setTab(tab);
  return true;
}

// ------------------------------------------------------------------------------------ start
(async function start() {
  const info = await api("/api/info");
  if (info.ok) fillExamples(info.data.examples);
  S.info = info.data;
  const tasks = await api("/api/tasks");
  if (tasks.ok) fillTasks(tasks.data.tasks);
  if (await restoreHash()) return;
  const initial = info.ok ? info.data.initial : null;
  let opened = false;
  if (initial) {
    const r = await api(`/api/open?path=${encodeURIComponent(initial)}`);
    if (r.ok) { await openDefaultOrExample(info.data); setTab("results"); openResult(initial); return; }
    opened = await openFile(initial);
  }
  if (!opened) await openDefaultOrExample(info.data);
  setTab("derive");
})();
// the Examples menu, grouped by what each file is (the view it opens in)
const KIND_LABEL = { experiment: "experiments (lmorph run)", growth: "growth files (lmorph grow)", grammar: "grammars (lmorph derive; turtle drawing)", study: "studies (lmorph study)", evolution: "evolutions (lmorph evolve)", random: "random-network tables (generator genomes)" };
const FILE_ONLY = new Set(["study", "evolution", "random"]);
function fillExamples(list) {
  const sel = $("#examples"), groups = new Map();
  for (const e of list) { const k = e.kind || "other"; if (!groups.has(k)) groups.set(k, []); groups.get(k).push(e.path); }
  for (const k of [...Object.keys(KIND_LABEL), "other"]) {
    if (!groups.has(k)) continue;
    const og = el("optgroup", { label: KIND_LABEL[k] || "other TOML files", "data-kind": k });
    for (const p of groups.get(k)) og.append(el("option", { value: p, text: p.replace(/^examples\//, "") }));
    sel.append(og);
  }
}
async function openDefaultOrExample(info) {
  const paper = (info.examples || []).find((e) => e.path === "examples/paper/experiment.toml");
  if (paper) await openFile(paper.path); else await openDefault();
}
window.addEventListener("resize", debounce(() => { if (S.run) drawErrorPlot(S.run), drawRunFrame(); }, 200));
