// Loads the wasm package built by scripts/build-web into www/pkg.
import init, { similarity } from './pkg/protograsp_web.js';

const $ = (id) => document.getElementById(id);
const read = (input) => input.files[0].arrayBuffer().then((b) => new Uint8Array(b));

await init();
document.body.dataset.state = 'idle';
$('go').disabled = false;
$('go').onclick = async () => {
  try {
    if (!$('a').files[0] || !$('b').files[0]) throw new Error('choose two files');
    const [a, b] = await Promise.all([read($('a')), read($('b'))]);
    const s = similarity(a, $('a').files[0].name, b, $('b').files[0].name, Number($('sigma').value), 1000, 0n);
    $('out').textContent = `s* = ${s.toFixed(6)}`;
    document.body.dataset.state = 'done';
  } catch (e) {
    $('out').textContent = `error: ${e}`;
    document.body.dataset.state = 'error';
  }
};
