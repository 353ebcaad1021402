// The paper's Fig. 4: the 2-D embedding of each preshape's candidates, clusters coloured,
// prototypes ringed. Plain SVG.

export const PALETTE = ['#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2', '#7f7f7f', '#bcbd22', '#17becf'];

const NS = 'http://www.w3.org/2000/svg';
const el = (name, attrs = {}, parent = null) => {
  const e = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
};

/// Draw into `root` one plot per embedding. `onPick(candidateIndex, embedding, i)`.
/// `prototypes`: candidate index -> prototype id. Returns a function selecting a candidate.
export function embeddingPlot(root, embeddings, candidates, prototypes, onPick) {
  root.textContent = '';
  const dots = new Map();
  for (const e of embeddings) {
    const W = 320, H = 190, pad = 18;
    const title = document.createElement('div');
    title.className = 'small';
    title.textContent = `${e.group}: ${e.candidates.length} candidates, ${e.k} clusters`;
    root.appendChild(title);
    const svg = el('svg', { width: W, height: H, viewBox: `0 0 ${W} ${H}`, role: 'img', 'aria-label': `embedding of the ${e.group} candidates` }, root);
    const xs = e.coords.map((c) => c[0]), ys = e.coords.map((c) => c[1]);
    const [x0, x1] = [Math.min(...xs), Math.max(...xs)], [y0, y1] = [Math.min(...ys), Math.max(...ys)];
    const sx = (x) => pad + ((x - x0) / (x1 - x0 || 1)) * (W - 2 * pad);
    const sy = (y) => H - pad - ((y - y0) / (y1 - y0 || 1)) * (H - 2 * pad);
    el('rect', { x: 0.5, y: 0.5, width: W - 1, height: H - 1, fill: 'none', stroke: '#ddd' }, svg);
    e.coords.forEach((c, i) => {
      const cand = e.candidates[i];
      const proto = prototypes.get(cand);
      const dot = el('circle', {
        cx: sx(c[0]).toFixed(1), cy: sy(c[1]).toFixed(1), r: proto !== undefined ? 6 : 3.5,
        fill: PALETTE[e.labels[i] % PALETTE.length], stroke: proto !== undefined ? '#000' : 'none', 'stroke-width': 1.5,
        'data-candidate': cand,
      }, svg);
      const info = candidates[cand] || {};
      el('title', {}, dot).textContent = `candidate ${cand}: ${info.demo} ${info.roi}, cluster ${e.labels[i]}${proto !== undefined ? ` (prototype #${proto})` : ''}`;
      dot.addEventListener('click', () => onPick(cand, e, i));
      dots.set(cand, dot);
    });
  }
  return (cand) => {
    for (const [k, d] of dots) d.setAttribute('stroke', k === cand ? '#e00' : (prototypes.has(k) ? '#000' : 'none'));
    const d = dots.get(cand);
    if (d && !prototypes.has(cand)) d.setAttribute('stroke-width', 2);
  };
}
