// report.html's script: sorts the ranked table, fills the details panel, switches the 3-D view.
(function () {
  'use strict';
  const data = JSON.parse(document.getElementById('fk-data').textContent);
  const root = document.documentElement;
  const table = document.getElementById('ranked');
  const viewer = document.getElementById('viewer');
  const details = document.getElementById('details');
  const seeThrough = document.getElementById('see-through');
  const inScene = new Set(data.scene_layouts.map(String));
  let selected = data.selected === null ? null : String(data.selected);

  function fmt(v, digits) {
    if (v === null || v === undefined || (typeof v === 'number' && !isFinite(v))) return '–';
    if (typeof v !== 'number') return String(v);
    return Number(v.toPrecision(digits || 4)).toString();
  }
  function el(tag, text, cls) {
    const e = document.createElement(tag);
    if (text !== undefined) e.textContent = text;
    if (cls) e.className = cls;
    return e;
  }

  // -- sorting: numbers numerically (missing last), text by locale; click again to reverse --
  function sortBy(th) {
    const tbody = table.tBodies[0];
    const idx = th.cellIndex;
    const numeric = th.dataset.kind === 'num';
    const dir = th.getAttribute('aria-sort') === 'ascending' ? -1 : 1;
    const rows = Array.from(tbody.rows);
    const key = (r) => r.cells[idx].dataset.v;
    rows.sort((a, b) => {
      const x = key(a), y = key(b);
      if (numeric) {
        const xm = x === '', ym = y === '';
        if (xm || ym) return xm === ym ? 0 : (xm ? 1 : -1);
        return dir * (parseFloat(x) - parseFloat(y));
      }
      return dir * x.localeCompare(y, undefined, {numeric: true});
    });
    for (const other of table.tHead.rows[0].cells) other.removeAttribute('aria-sort');
    th.setAttribute('aria-sort', dir === 1 ? 'ascending' : 'descending');
    tbody.append(...rows);
    root.dataset.sortedBy = th.dataset.key;
  }

  // -- the details panel of the selected layout --
  function renderDetails(id) {
    details.replaceChildren();
    const d = data.layouts[id];
    if (!d) return;
    details.append(el('h3', 'Layout ' + id + (d.rank ? ' (rank ' + d.rank + ')' : '')));
    const facts = el('p');
    facts.textContent = 'p = ' + fmt(d.p) + ', safety factor ' + fmt(d.safety_factor) +
      ', σ = ' + fmt(d.sigma) + ', accessibility ' + fmt(d.accessibility, 3) +
      ', clearance ' + fmt(d.min_clearance, 3) + ' ' + data.units + ', wrench rank ' + d.wrench_rank +
      ', faces ' + d.faces;
    details.append(facts, el('p', d.category_text, 'cat'));
    if (d.reason) details.append(el('p', d.reason, 'muted'));
    if (!inScene.has(id)) details.append(el('p', 'This layout is not drawn in the 3-D view.', 'note'));
    const t = el('table');
    const head = ['#', 'role', 'face', 'x', 'y', 'z', 'nx', 'ny', 'nz', 'normal force', 'ξ bound'];
    const tr = el('tr');
    for (const h of head) tr.append(el('th', h));
    t.append(el('thead')); t.tHead.append(tr);
    const tb = el('tbody');
    for (const c of d.contacts) {
      const row = el('tr');
      // positions to 5 digits, normals (unit vectors) and forces to 3
      c.forEach((v, i) => row.append(el('td', i < 3 ? String(v) : fmt(v, i >= 6 ? 3 : 5))));
      tb.append(row);
    }
    t.append(tb);
    details.append(t, el('p', 'Normals (nx, ny, nz) point into the material. Normal forces come from ' +
      "the LP's dual solution; ξ bound is the inclination bound of eq. (36) of Zheng & Qian (2006).", 'muted'));
  }

  // -- the 3-D view: only the selected layout's fixels (locators, clamps; a built layout's plate and
  //    elements) and force arrows are opaque --
  function applyView() {
    if (!viewer.loaded || !viewer.model) return;
    for (const m of viewer.model.materials) {
      const match = /^(layout|clamps|normals|plate)-(.+)$/.exec(m.name || '');
      const pbr = m.pbrMetallicRoughness;
      const c = pbr.baseColorFactor;
      if (match) {
        pbr.setBaseColorFactor([c[0], c[1], c[2], match[2] === selected ? 1 : 0]);
      } else if (m.name === 'part') {
        m.setAlphaMode(seeThrough.checked ? 'BLEND' : 'OPAQUE');
        pbr.setBaseColorFactor([c[0], c[1], c[2], seeThrough.checked ? 0.7 : 1]);
      }
    }
    viewer.dataset.shownLayout = selected !== null && inScene.has(selected) ? selected : '';
    root.dataset.viewUpdates = String(Number(root.dataset.viewUpdates || 0) + 1);
  }

  function select(id) {
    selected = String(id);
    if (table) for (const r of table.tBodies[0].rows) r.setAttribute('aria-selected', String(r.dataset.layout === selected));
    root.dataset.selectedLayout = selected;
    renderDetails(selected);
    applyView();
  }

  if (table) {
    for (const th of table.tHead.rows[0].cells) {
      th.addEventListener('click', () => sortBy(th));
      th.addEventListener('keydown', (e) => { if (e.key === 'Enter' || e.key === ' ') { e.preventDefault(); sortBy(th); } });
    }
    table.tBodies[0].addEventListener('click', (e) => {
      const tr = e.target.closest('tr[data-layout]');
      if (tr) select(tr.dataset.layout);
    });
    table.tBodies[0].addEventListener('keydown', (e) => {
      const tr = e.target.closest('tr[data-layout]');
      if (tr && (e.key === 'Enter' || e.key === ' ')) { e.preventDefault(); select(tr.dataset.layout); }
    });
  }
  seeThrough.addEventListener('change', applyView);
  viewer.addEventListener('load', () => { viewer.dataset.loaded = 'true'; applyView(); });
  viewer.addEventListener('error', (e) => {
    viewer.dataset.loaded = 'error';
    details.prepend(el('p', 'The 3-D view could not load: ' + ((e.detail && e.detail.type) || 'error'), 'note'));
  });
  if (selected !== null) select(selected);
  root.dataset.ready = 'true';
})();
