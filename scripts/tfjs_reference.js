// The reference runtime for TriPose's TensorFlow.js loader: runs a graph
// model with @tensorflow/tfjs (pure JavaScript, CPU backend; installed by
// scripts/vendor_models.sh) on inputs given as .npy files, and writes every
// output as JSON. No TriPose code is involved.
//
//   node scripts/tfjs_reference.js MODEL.json OUT.json INPUT.npy [INPUT.npy...]
//
// TFJS_REPEAT=N runs the model N more times after the first and adds their
// median milliseconds as "median_ms" (the first run includes tfjs's setup).
//
// Inputs are matched to the signature's inputs in order (int32 or float32
// .npy, C order; cast to the input's dtype). OUT.json: {"outputs": [{"name", "shape", "data"}], "ms"}.
'use strict';
const fs = require('fs');
const path = require('path');

const root = path.resolve(__dirname, '..');
const tf = require(path.join(root, 'third_party/models/node_modules/@tensorflow/tfjs'));

function readNpy(file) {
  const buf = fs.readFileSync(file);
  if (buf.toString('latin1', 1, 6) !== 'NUMPY') throw new Error(file + ': not a .npy file');
  const major = buf[6];
  const hlen = major === 1 ? buf.readUInt16LE(8) : buf.readUInt32LE(8);
  const hstart = major === 1 ? 10 : 12;
  const header = buf.toString('latin1', hstart, hstart + hlen);
  const descr = /'descr':\s*'([^']+)'/.exec(header)[1];
  const shape = /'shape':\s*\(([^)]*)\)/.exec(header)[1].split(',').map((s) => s.trim()).filter((s) => s.length).map(Number);
  if (/'fortran_order':\s*True/.test(header)) throw new Error(file + ': Fortran order');
  const data = buf.subarray(hstart + hlen);
  const ab = data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength);
  if (descr === '<i4') return tf.tensor(new Int32Array(ab), shape, 'int32');
  if (descr === '<f4') return tf.tensor(new Float32Array(ab), shape, 'float32');
  throw new Error(file + ': dtype ' + descr + ' (int32 or float32 only)');
}

async function main() {
  const [modelPath, outPath, ...inputs] = process.argv.slice(2);
  if (!modelPath || !outPath || inputs.length === 0) {
    console.error('usage: node scripts/tfjs_reference.js MODEL.json OUT.json INPUT.npy...');
    process.exit(2);
  }
  await tf.setBackend('cpu');
  const model = JSON.parse(fs.readFileSync(modelPath, 'utf8'));
  const dir = path.dirname(modelPath);
  const specs = [];
  const shards = [];
  for (const group of model.weightsManifest) {
    for (const p of group.paths) shards.push(fs.readFileSync(path.join(dir, p)));
    specs.push(...group.weights);
  }
  const all = Buffer.concat(shards);
  const weightData = all.buffer.slice(all.byteOffset, all.byteOffset + all.byteLength);
  const gm = await tf.loadGraphModel(tf.io.fromMemory({
    modelTopology: model.modelTopology, weightSpecs: specs, weightData,
    format: model.format, generatedBy: model.generatedBy, convertedBy: model.convertedBy,
    signature: model.signature,
  }));
  const feed = {};
  gm.inputs.forEach((inp, i) => {
    let t = readNpy(inputs[i]);
    if (inp.dtype && inp.dtype !== t.dtype) t = tf.cast(t, inp.dtype);
    feed[inp.name] = t;
  });
  const names = gm.outputs.map((o) => o.name);
  const t0 = Date.now();
  let outs = gm.execute(feed, names);
  const ms = Date.now() - t0;
  if (!Array.isArray(outs)) outs = [outs];
  const result = { outputs: [], ms };
  const repeat = parseInt(process.env.TFJS_REPEAT || '0', 10);
  if (repeat > 0) {
    const times = [];
    for (let r = 0; r < repeat; ++r) {
      const t1 = process.hrtime.bigint();
      const o = gm.execute(feed, names);
      (Array.isArray(o) ? o : [o]).forEach((t) => { t.dataSync(); t.dispose(); });
      times.push(Number(process.hrtime.bigint() - t1) / 1e6);
    }
    times.sort((a, b) => a - b);
    result.median_ms = times[Math.floor(times.length / 2)];
  }
  for (let i = 0; i < outs.length; ++i) {
    result.outputs.push({ name: names[i], shape: outs[i].shape, data: Array.from(outs[i].dataSync()) });
  }
  fs.writeFileSync(outPath, JSON.stringify(result));
}

main().catch((e) => { console.error(e.stack || String(e)); process.exit(1); });
