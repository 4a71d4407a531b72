// The run report page (runtime/html_report.h): renders the JSON in
// #run-data. Plain DOM and canvas, no framework, nothing loaded from
// anywhere: the page must work from a file with the network off.
(function () {
  'use strict';
  const started = performance.now();

  const errorBox = document.getElementById('js-errors');
  function reportError(message) {
    errorBox.hidden = false;
    errorBox.textContent += message + '\n';
    document.getElementById('render-status').textContent = 'error: ' + message;
  }
  window.addEventListener('error', function (event) { reportError(String(event.message)); });

  const $ = function (id) { return document.getElementById(id); };
  function el(tag, props, children) {
    const node = document.createElement(tag);
    if (props) {
      for (const key of Object.keys(props)) {
        if (key === 'text') node.textContent = props[key];
        else if (key === 'cls') node.className = props[key];
        else if (key === 'style') node.style.cssText = props[key];
        else node.setAttribute(key, props[key]);
      }
    }
    for (const child of children || []) node.appendChild(child);
    return node;
  }
  function fixed(x, digits) { return Number(x).toFixed(digits); }
  function row(cells, header) {
    return el('tr', null, cells.map(function (c) {
      const cell = typeof c === 'object' ? c : { text: String(c) };
      return el(header ? 'th' : 'td', cell);
    }));
  }
  function num(text) { return { text: text, cls: 'num' }; }
  function setFigure(id, value, digits) {
    const node = $(id);
    node.textContent = fixed(value, digits);
    node.setAttribute('data-value', String(value));
  }

  const data = JSON.parse($('run-data').textContent);
  const s = data.summary;
  const cores = data.cores;
  const categories = ['synaptic_ops', 'compartment_updates', 'spike_routing', 'barrier'];
  const categoryName = {
    synaptic_ops: 'synaptic ops', compartment_updates: 'compartment updates',
    spike_routing: 'spike routing', barrier: 'barrier', x86_host: 'host: x86 + channel'
  };
  const categoryColour = {
    synaptic_ops: '#3f74b5', compartment_updates: '#4f9a6b', spike_routing: '#d08a2e',
    barrier: '#9aa3ab', x86_host: '#8c5fb0'
  };

  function sumCores(f) {
    let total = 0;
    for (const core of cores) total += f(core);
    return total;
  }
  function coreEnergy(core) {
    let total = 0;
    for (const k of categories) total += core.energy_uj[k];
    return total;
  }

  function renderHeader() {
    document.title = data.title;
    $('title').textContent = data.title;
    $('run-line').textContent = s.inferences + ' inferences of ' + s.program + ', T = ' +
      s.timesteps + ' (' + s.epoch_steps + ' steps per inference), reset ' + s.reset +
      ', timing ' + s.timing + ', energy profile ' + s.energy_profile + '.';
  }

  // The totals, recomputed from the per-core figures: they must equal the
  // JSON report's, which a test checks.
  function renderTotals() {
    const chip = {};
    let chipTotal = 0;
    for (const k of categories) {
      chip[k] = sumCores(function (c) { return c.energy_uj[k]; });
      chipTotal += chip[k];
      setFigure('energy-' + k + '-uj', chip[k], 3);
    }
    setFigure('energy-chip-uj', chipTotal, 3);
    setFigure('energy-x86_host-uj', s.host_uj, 3);
    setFigure('energy-total-uj', chipTotal + s.host_uj, 3);
    setFigure('energy-static-uj', s.static_uj, 1);
    setFigure('time-chip-us', s.chip_us, 1);
    setFigure('time-host-us', s.host_us, 1);
    const totalUs = s.chip_us + s.host_us;
    setFigure('time-total-us', totalUs, 1);
    setFigure('inferences-per-second', totalUs > 0 ? 1e6 / totalUs : 0, 1);
    setFigure('count-synaptic_ops', sumCores(function (c) { return c.counters.synaptic_ops; }), 0);
    setFigure('count-compartment_updates', sumCores(function (c) {
      return c.counters.compartment_updates_active + c.counters.compartment_updates_inactive;
    }), 0);
    setFigure('count-spikes', sumCores(function (c) { return c.counters.spikes_out; }), 1);
    setFigure('count-hops', sumCores(function (c) {
      return c.counters.hops_east_west + c.counters.hops_north_south + c.counters.hops_inter_chip;
    }), 1);
    const basis = { chip: s.energy_basis, host: s.host_basis, timing: s.timing_basis };
    for (const node of document.querySelectorAll('[data-basis]')) {
      node.textContent = basis[node.getAttribute('data-basis')];
    }
    const parts = categories.map(function (k) { return [k, chip[k]]; });
    parts.push(['x86_host', s.host_uj]);
    const total = chipTotal + s.host_uj;
    const track = el('div', { cls: 'track' }, parts.map(function (p) {
      return el('div', {
        cls: 'seg', title: categoryName[p[0]] + ': ' + fixed(p[1], 3) + ' uJ',
        style: 'width:' + (total > 0 ? 100 * p[1] / total : 0) + '%;background:' + categoryColour[p[0]]
      });
    }));
    const legend = el('div', { cls: 'note' }, parts.map(function (p) {
      return el('span', { style: 'margin-right:12px' }, [
        el('span', { cls: 'swatch', style: 'background:' + categoryColour[p[0]] }),
        document.createTextNode(categoryName[p[0]] + ' ' +
          (total > 0 ? fixed(100 * p[1] / total, 1) : '0') + ' %')]);
    }));
    $('category-bars').append(el('div', { cls: 'bar-row' }, [
      el('div', { cls: 'label', text: 'energy per inference' }), track,
      el('div', { cls: 'value', text: fixed(total, 3) + ' uJ' })]), legend);
  }

  function renderPaper() {
    if (!s.paper) return;
    const p = s.paper;
    const energy = sumCores(coreEnergy) + s.host_uj;
    const totalUs = s.chip_us + s.host_us;
    const ips = totalUs > 0 ? 1e6 / totalUs : 0;
    const table = $('paper-table');
    table.append(row(['figure', num('this run'), num('paper'), num('ratio'), 'basis'], true));
    table.append(row(['dynamic energy per inference (uJ)', num(fixed(energy, 2)),
      num(fixed(p.energy_uj, 2)), num(fixed(energy / p.energy_uj, 3)),
      { text: 'this run: modelled chip + calibrated host; paper: ' + p.source, cls: 'basis' }]));
    table.append(row(['inferences per second', num(fixed(ips, 0)),
      num(fixed(p.inferences_per_second, 0)), num(fixed(ips / p.inferences_per_second, 3)),
      { text: 'this run: modelled chip time + calibrated host time; paper: measured', cls: 'basis' }]));
    $('paper').hidden = false;
  }

  // ------------------------------------------------------------- the mesh
  const limits = data.limits;
  const measures = [
    { name: 'chip energy (all categories)', unit: 'uJ per inference', f: coreEnergy, digits: 4 },
    { name: 'energy: synaptic ops', unit: 'uJ per inference', f: function (c) { return c.energy_uj.synaptic_ops; }, digits: 4 },
    { name: 'energy: compartment updates', unit: 'uJ per inference', f: function (c) { return c.energy_uj.compartment_updates; }, digits: 4 },
    { name: 'energy: spike routing', unit: 'uJ per inference', f: function (c) { return c.energy_uj.spike_routing; }, digits: 4 },
    { name: 'synaptic ops', unit: 'per inference', f: function (c) { return c.counters.synaptic_ops; }, digits: 1 },
    { name: 'spikes out', unit: 'per inference', f: function (c) { return c.counters.spikes_out; }, digits: 2 },
    { name: 'compartments used', unit: 'of ' + limits.compartments, f: function (c) { return c.compartments; }, digits: 0 },
    { name: 'synapse memory used', unit: 'bits of ' + limits.synapse_bits, f: function (c) { return c.synapse_bits; }, digits: 0 },
    { name: 'input axons used', unit: 'of ' + limits.input_axons, f: function (c) { return c.input_axons; }, digits: 0 },
    { name: 'output axons used', unit: 'of ' + limits.output_axons, f: function (c) { return c.output_axons; }, digits: 0 }
  ];

  function colour(t) {
    // Pale yellow (0) through orange to dark red (the largest core).
    const x = Math.max(0, Math.min(1, t));
    return 'hsl(' + (55 - 55 * x) + ',85%,' + (90 - 55 * x) + '%)';
  }
  function percent(used, limit) { return fixed(100 * used / limit, 1) + ' %'; }

  function coreTable(core) {
    const rows = [
      ['core', core.id + ' (chip ' + core.chip + ', tile ' + core.x + ',' + core.y + ', core ' + core.c + ')'],
      ['compartments', core.compartments + ' (' + percent(core.compartments, limits.compartments) + ')'],
      ['input axons', core.input_axons + ' (' + percent(core.input_axons, limits.input_axons) + ')'],
      ['output axons', core.output_axons + ' (' + percent(core.output_axons, limits.output_axons) + ')'],
      ['synapses', String(core.synapses)],
      ['synapse bits', core.synapse_bits + ' (' + percent(core.synapse_bits, limits.synapse_bits) + ')'],
      ['profiles', core.profiles + ' of ' + limits.profiles]
    ];
    for (const slice of core.slices) {
      rows.push(['compartments ' + slice.first + '..' + (slice.first + slice.count - 1),
        slice.what + (slice.what.indexOf('bias') === 0 ? '' : ' from ' + slice.first_neuron)]);
    }
    for (const k of categories) {
      rows.push(['energy: ' + categoryName[k], fixed(core.energy_uj[k], 5) + ' uJ/inference (modelled)']);
    }
    for (const name of Object.keys(core.counters)) {
      if (core.counters[name] !== 0) rows.push([name, fixed(core.counters[name], 2) + ' per inference (counted)']);
    }
    return el('table', null, rows.map(function (r) { return row(r); }));
  }

  let coreCells = [];
  function renderMesh() {
    const g = data.geometry;
    const byPlace = new Map();
    for (const core of cores) byPlace.set(core.chip + ':' + core.x + ':' + core.y + ':' + core.c, core);
    const usedChips = Array.from(new Set(cores.map(function (c) { return c.chip; }))).sort(function (a, b) { return a - b; });
    const mesh = $('mesh');
    const tip = $('core-tip');
    for (const chip of usedChips) {
      const tiles = el('div', { cls: 'tiles', style: 'grid-template-columns:repeat(' + g.tiles_x + ',auto)' });
      for (let y = g.tiles_y - 1; y >= 0; --y) {
        for (let x = 0; x < g.tiles_x; ++x) {
          const tile = el('div', { cls: 'tile', title: 'tile ' + x + ',' + y });
          tile.append(el('div', { cls: 'tile-label', text: x + ',' + y }));
          for (let c = 0; c < g.cores_per_tile; ++c) {
            const core = byPlace.get(chip + ':' + x + ':' + y + ':' + c);
            if (!core) {
              tile.append(el('div', { cls: 'core', title: 'core ' + c + ' of tile ' + x + ',' + y + ': unused' }));
              continue;
            }
            const cell = el('div', { cls: 'core used', tabindex: '0', 'data-core-id': String(core.id) });
            const show = function (event) {
              tip.replaceChildren(coreTable(core));
              tip.hidden = false;
              const r = cell.getBoundingClientRect();
              const px = event && event.clientX !== undefined ? event.clientX : r.right;
              const py = event && event.clientY !== undefined ? event.clientY : r.bottom;
              tip.style.left = Math.min(px + 14, window.innerWidth - 430) + 'px';
              tip.style.top = Math.min(py + 14, window.innerHeight - tip.offsetHeight - 8) + 'px';
            };
            const hide = function () { tip.hidden = true; };
            cell.addEventListener('mouseenter', show);
            cell.addEventListener('mousemove', show);
            cell.addEventListener('focus', function () { show(null); });
            cell.addEventListener('mouseleave', hide);
            cell.addEventListener('blur', hide);
            coreCells.push([cell, core]);
            tile.append(cell);
          }
          tiles.append(tile);
        }
      }
      mesh.append(el('div', { cls: 'chip' }, [
        el('div', { cls: 'chip-title', text: 'chip ' + chip + ' (' + g.tiles_x + ' x ' + g.tiles_y + ' tiles)' }), tiles]));
    }
    if (g.chips > usedChips.length) {
      mesh.append(el('p', { cls: 'note', text: (g.chips - usedChips.length) + ' of the ' + g.chips + ' chips hold no core of the program and are not drawn.' }));
    }
    $('core-count').textContent = String(cores.length);
    const select = $('measure');
    measures.forEach(function (m, i) { select.append(el('option', { value: String(i), text: m.name })); });
    select.addEventListener('change', paintMesh);
    paintMesh();
  }
  function paintMesh() {
    const m = measures[Number($('measure').value) || 0];
    let max = 0;
    for (const pair of coreCells) max = Math.max(max, m.f(pair[1]));
    for (const pair of coreCells) {
      const v = m.f(pair[1]);
      pair[0].style.background = colour(max > 0 ? v / max : 0);
      pair[0].title = 'core ' + pair[1].id + ': ' + m.name + ' ' + fixed(v, m.digits) + ' ' + m.unit;
    }
    $('measure-unit').textContent = '(' + m.unit + ')';
    $('legend-min').textContent = '0';
    $('legend-max').textContent = fixed(max, m.digits);
  }

  // ------------------------------------------------------------ the layers
  function renderLayers() {
    const table = $('layer-table');
    const groups = data.layer_energy;
    let max = 0;
    for (const g of groups) max = Math.max(max, g.synaptic_ops + g.compartment_updates + g.spike_routing);
    table.append(row(['group', num('cores'), num('synaptic ops'), num('compartment updates'),
      num('spike routing'), num('total (uJ/inference)'), 'share', 'split'], true));
    let apportioned = false;
    for (const g of groups) {
      const total = g.synaptic_ops + g.compartment_updates + g.spike_routing;
      const bar = el('div', { cls: 'track', style: 'width:160px' }, ['synaptic_ops', 'compartment_updates', 'spike_routing'].map(function (k) {
        return el('div', { cls: 'seg', style: 'width:' + (max > 0 ? 100 * g[k] / max : 0) + '%;background:' + categoryColour[k] });
      }));
      bar.style.display = 'flex';
      bar.style.height = '12px';
      apportioned = apportioned || !g.exact;
      table.append(row([g.name, num(String(g.cores)), num(fixed(g.synaptic_ops, 4)),
        num(fixed(g.compartment_updates, 4)), num(fixed(g.spike_routing, 4)), num(fixed(total, 4)),
        { text: '' }, g.exact ? 'counted' : 'apportioned']));
      table.lastChild.children[6].append(bar);
    }
    $('layer-note').textContent = 'Energy ' + s.energy_basis + ', per inference. ' +
      (apportioned ? 'Where a core holds several groups, its energy is split among them in proportion to their compartments (marked apportioned): the counters are per core, not per layer.'
        : 'Every core holds one group, so each figure is that group\'s counted work.');
  }

  // ---------------------------------------------------- raster and timing
  const trace = data.trace;
  function decodeSteps(text) {
    return text.split(';').map(function (step) {
      return step.length === 0 ? [] : step.split(',').map(function (v) { return parseInt(v, 36); });
    });
  }

  function renderRaster(n) {
    const canvas = $('raster-canvas');
    const ctx = canvas.getContext('2d');
    const inf = trace.inferences[n];
    const steps = trace.steps;
    const spikes = decodeSteps(inf.spikes);
    const inputs = decodeSteps(inf.in);
    const outputs = decodeSteps(inf.out);
    const sched = data.schedule;
    // Blocks top to bottom: host inputs, the groups, the outputs.
    const blocks = [{ name: 'host input spikes', rows: trace.inputs }];
    for (const gr of trace.groups) blocks.push({ name: gr.name, rows: gr.rows, first: gr.first });
    blocks.push({ name: 'output spikes', rows: trace.outputs });
    const totalRows = blocks.reduce(function (a, b) { return a + b.rows; }, 0);
    const scaled = Math.max(1, Math.min(6, Math.floor(560 / Math.max(1, totalRows))));
    // Small blocks (inputs, outputs, a 2-neuron layer) stay readable.
    for (const b of blocks) b.px = b.rows <= 32 ? Math.max(scaled, 4) : scaled;
    const gap = 14, left = 150, top = 18;
    const height = top + blocks.reduce(function (a, b) { return a + b.rows * b.px; }, 0) +
      gap * blocks.length + 24;
    const width = canvas.width;
    canvas.height = height;
    const colW = (width - left - 10) / steps;
    ctx.clearRect(0, 0, width, height);
    ctx.font = '11px sans-serif';
    ctx.fillStyle = '#5b6670';
    for (let st = 1; st <= steps; ++st) ctx.fillText(String(st), left + (st - 0.5) * colW - 3, 12);
    ctx.fillStyle = 'rgba(47,109,181,0.07)';
    ctx.fillRect(left + (sched.output_first - 1) * colW, top, (sched.output_last - sched.output_first + 1) * colW, height - top - 20);
    let y = top;
    const blockTop = [];
    for (const b of blocks) {
      blockTop.push(y);
      ctx.fillStyle = '#1d2329';
      ctx.fillText(b.name + ' (' + b.rows + ')', 4, y + Math.min(10, b.rows * b.px / 2 + 4));
      ctx.strokeStyle = '#d5dbe0';
      ctx.strokeRect(left, y - 1, width - left - 10, b.rows * b.px + 2);
      y += b.rows * b.px + gap;
    }
    const dot = function (block, r, st, fill) {
      ctx.fillStyle = fill;
      const px = blocks[block].px;
      ctx.fillRect(left + (st - 1) * colW + 1, blockTop[block] + r * px, Math.max(1, colW - 2), px);
    };
    let shown = 0;
    inputs.forEach(function (list, t) {
      for (const i of list) { dot(0, i, sched.input_first + t, '#8c5fb0'); ++shown; }
    });
    spikes.forEach(function (list, st) {
      for (const r of list) {
        for (let b = 1; b < blocks.length - 1; ++b) {
          if (r >= blocks[b].first && r < blocks[b].first + blocks[b].rows) {
            dot(b, r - blocks[b].first, st + 1, '#1d2329');
            ++shown;
            break;
          }
        }
      }
    });
    outputs.forEach(function (list, st) {
      for (const o of list) { dot(blocks.length - 1, o, st + 1, '#c0392b'); ++shown; }
    });
    ctx.fillStyle = '#5b6670';
    ctx.fillText('step (shaded: output window ' + sched.output_first + '..' + sched.output_last + ')', left, height - 6);
    $('inference-result').textContent = 'output counts ' + inf.counts[0] + ', ' + inf.counts[1] +
      '; wheels ' + fixed(inf.wheels_mps[0], 3) + ', ' + fixed(inf.wheels_mps[1], 3) + ' m/s; chip ' +
      fixed(inf.chip_uj, 4) + ' uJ (modelled)' + (s.timing === 'cycle' ? ', ' + fixed(inf.chip_us, 2) + ' us (modelled)' : '');
    canvas.setAttribute('data-spikes-drawn', String(shown));
  }

  const phaseColour = { input: '#3f74b5', update: '#4f9a6b', output: '#d08a2e', network: '#8c5fb0', barrier: '#9aa3ab' };
  function renderTiming(n) {
    const bars = $('timing-bars');
    const table = $('timing-table');
    bars.replaceChildren();
    table.replaceChildren();
    const inf = trace && trace.inferences[n];
    if (!inf || !inf.timing) {
      $('timing-note').textContent = s.timing === 'cycle' ? 'No timed inference was recorded.'
        : 'Not timed: this run used --timing functional (' + s.timing_basis + '). Run with --timing cycle for the per-step critical path.';
      return;
    }
    let max = 0, sum = 0;
    for (const p of inf.timing) { max = Math.max(max, p[0]); sum += p[0]; }
    $('timing-note').textContent = 'Inference ' + n + ', ' + s.timing_basis + '. Each bar is one step: the busiest core\'s input, update and output stages, the network time after it finished, then the barrier. Sum of the steps: ' +
      fixed(sum / 1000, 3) + ' us (this inference\'s chip time: ' + fixed(inf.chip_us, 3) + ' us).';
    table.append(row([num('step'), num('latency (ns)'), num('active'), num('barrier'), 'critical core', 'critical phase'], true));
    inf.timing.forEach(function (p, i) {
      const parts = [['input', p[5]], ['update', p[6]], ['output', p[7]], ['network', p[8]], ['barrier', p[2]]];
      const track = el('div', { cls: 'track' }, parts.map(function (q) {
        return el('div', { cls: 'seg', title: q[0] + ': ' + fixed(q[1], 1) + ' ns',
          style: 'width:' + (max > 0 ? 100 * q[1] / max : 0) + '%;background:' + phaseColour[q[0]] });
      }));
      bars.append(el('div', { cls: 'bar-row' }, [el('div', { cls: 'label', text: 'step ' + (i + 1) + ': core ' + p[3] + ', ' + p[4] }),
        track, el('div', { cls: 'value', text: fixed(p[0], 1) + ' ns' })]));
      table.append(row([num(String(i + 1)), num(fixed(p[0], 1)), num(fixed(p[1], 1)), num(fixed(p[2], 1)), String(p[3]), p[4]]));
    });
    bars.append(el('div', { cls: 'note' }, Object.keys(phaseColour).map(function (k) {
      return el('span', { style: 'margin-right:12px' }, [el('span', { cls: 'swatch', style: 'background:' + phaseColour[k] }), document.createTextNode(k)]);
    })));
  }

  function renderTrace() {
    if (!trace || trace.recorded === 0) {
      $('raster-controls').hidden = true;
      $('raster-canvas').hidden = true;
      $('raster-note').textContent = 'No inference was recorded step by step.';
      renderTiming(0);
      return;
    }
    const input = $('inference');
    input.max = String(trace.recorded - 1);
    $('inference-range').textContent = '(0..' + (trace.recorded - 1) + ' recorded of ' + trace.observed + ')';
    $('raster-note').textContent = 'Each mark is a spike at a step (columns) of a row: the host\'s input spikes, the input relays, every layer\'s neurons, and the output ports. Bias neurons are not drawn. ' +
      (trace.truncated ? 'Recording stopped early: the spike buffer was full.' : '');
    const update = function () {
      const n = Math.max(0, Math.min(trace.recorded - 1, Math.floor(Number(input.value) || 0)));
      renderRaster(n);
      renderTiming(n);
    };
    input.addEventListener('change', update);
    input.addEventListener('input', update);
    update();
  }

  function renderNavigation() {
    const nav = data.navigation;
    if (!nav) return;
    const table = $('navigation-table');
    table.append(row(['figure', 'value'], true));
    for (const key of Object.keys(nav)) {
      const v = nav[key];
      table.append(row([key, typeof v === 'object' ? JSON.stringify(v) : String(v)]));
    }
    $('navigation').hidden = false;
  }

  try {
    renderHeader();
    renderTotals();
    renderPaper();
    renderMesh();
    renderLayers();
    renderTrace();
    renderNavigation();
    if (errorBox.hidden) $('render-status').textContent = 'ok';
    // Script time from parse to the last section drawn (the browser's own
    // layout and paint come after).
    $('render-status').setAttribute('data-render-ms', fixed(performance.now() - started, 1));
  } catch (e) {
    reportError(e && e.stack ? e.stack : String(e));
  }
})();
