/*
 * The interactive 3D view of report.html: the object, the gripper, the contacts with their friction
 * cones and the tool path, drawn with three.js (the THREE global of the vendored bundle), and a time
 * slider with a play button that plays the pick.
 *
 * Frames and units: millimetres, robot base frame base_link, Z up. The data (JSON in #view3d-data,
 * written by pg_bringup/report/view3d.py) gives every mesh in its parent frame: "object" (placed by the
 * base <- object pose: static, or per frame when frames.object is given), "tool0" (placed by the
 * base <- tool0 pose of the frame) or "base". Positions are base64 little-endian float32, indices
 * base64 uint16/uint32, poses base64 float32 4x4 column-major.
 *
 * The URL fragment #t=SECONDS picks the moment shown (and scrolls the view into sight when it is not),
 * the same way the slider does, so that a link can point at a moment of the pick and a headless browser
 * can take a picture of it; moving the slider writes the fragment back. Nothing is drawn until something
 * changes (no render loop while idle), and nothing depends on the clock unless "play" is pressed, so the
 * same moment gives the same picture. #view3d-root reports data-state (ready, no-webgl), data-frame
 * and data-canvas-rect (the canvas in viewport pixels: left, top, width, height) for such a check.
 */
(function () {
  'use strict';
  const root = document.getElementById('view3d-root');
  if (!root) return;
  const data = JSON.parse(document.getElementById('view3d-data').textContent);
  const stage = document.getElementById('view3d-stage');
  const canvas = document.getElementById('view3d-canvas');
  const labelsBox = document.getElementById('view3d-labels');
  const slider = document.getElementById('view3d-time');
  const clock = document.getElementById('view3d-clock');
  const playButton = document.getElementById('view3d-play');

  function say(message, state) {
    const box = document.getElementById('view3d-message');
    box.textContent = message;
    box.hidden = false;
    root.dataset.state = state;
  }

  // A context of our own first: without WebGL the page says so instead of three.js throwing.
  const gl = canvas.getContext('webgl2', { antialias: true, preserveDrawingBuffer: true });
  if (!gl) {
    say('This browser cannot draw WebGL 2, so there is no 3D view; the pictures below show the design.', 'no-webgl');
    return;
  }

  // --- decoding -------------------------------------------------------------------------------------
  function bytes(base64) {
    const raw = atob(base64);
    const out = new Uint8Array(raw.length);
    for (let i = 0; i < raw.length; i++) out[i] = raw.charCodeAt(i);
    return out.buffer;
  }
  const floats = (base64) => new Float32Array(bytes(base64));
  const indices = (base64, size) => (size === 2 ? new Uint16Array(bytes(base64)) : new Uint32Array(bytes(base64)));
  function matrices(base64) {
    const values = floats(base64);
    const out = [];
    for (let i = 0; i < values.length; i += 16) out.push(new THREE.Matrix4().fromArray(values, i));
    return out;
  }

  // --- scene ----------------------------------------------------------------------------------------
  const renderer = new THREE.WebGLRenderer({ canvas: canvas, context: gl, antialias: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xf6f7f9);
  const camera = new THREE.PerspectiveCamera(35, 1, 1, 1e5);
  camera.up.set(0, 0, 1);
  scene.add(camera);
  const sky = new THREE.HemisphereLight(0xffffff, 0x8c929c, 1.9);
  sky.position.set(0, 0, 1);
  scene.add(sky);
  // A key light that moves with the camera, so that every side is lit when the view is turned to it.
  const key = new THREE.DirectionalLight(0xffffff, 1.4);
  key.position.set(0.4, 0.6, 1);
  key.target.position.set(0, 0, -1);
  camera.add(key, key.target);

  const parents = { base: new THREE.Group(), object: new THREE.Group(), tool0: new THREE.Group() };
  parents.object.matrixAutoUpdate = false;
  parents.tool0.matrixAutoUpdate = false;
  scene.add(parents.base, parents.object, parents.tool0);

  for (const m of data.meshes) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(floats(m.positions), 3));
    geometry.setIndex(new THREE.BufferAttribute(indices(m.indices, m.index_bytes), 1));
    const transparent = m.opacity < 1;
    const material = new THREE.MeshPhongMaterial({
      color: m.color,
      flatShading: true, // face normals from the shader: decimated meshes have no trustworthy vertex normals
      side: THREE.DoubleSide, // an imported or decimated mesh may have faces of mixed orientation
      shininess: 25,
      transparent: transparent,
      opacity: m.opacity,
      depthWrite: !transparent,
    });
    const mesh = new THREE.Mesh(geometry, material);
    mesh.name = m.name;
    mesh.renderOrder = transparent ? 1 : 0;
    parents[m.parent].add(mesh);
  }
  for (const l of data.lines) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(floats(l.points), 3));
    parents[l.parent].add(new THREE.Line(geometry, new THREE.LineBasicMaterial({ color: l.color })));
  }

  const size = data.views.grasp.radius;
  const labels = data.contacts.map(function (c) {
    const ball = new THREE.Mesh(
      new THREE.SphereGeometry(0.035 * size, 16, 12),
      new THREE.MeshPhongMaterial({ color: c.color, shininess: 40 })
    );
    ball.position.fromArray(c.position);
    parents.object.add(ball);
    const label = document.createElement('span');
    label.textContent = c.label;
    label.style.color = c.color;
    labelsBox.appendChild(label);
    return { ball: ball, label: label };
  });

  const frames = data.frames;
  const toolPoses = frames ? matrices(frames.tool0) : [];
  const objectPoses = frames && frames.object ? matrices(frames.object) : null;
  const objectPose = new THREE.Matrix4().fromArray(data.object_pose);
  if (frames && frames.t.length > 1) {
    const points = [];
    const colors = [];
    for (let i = 0; i < toolPoses.length; i++) {
      const p = new THREE.Vector3().setFromMatrixPosition(toolPoses[i]);
      points.push(p.x, p.y, p.z);
      const c = new THREE.Color(frames.phase_colors[frames.phase[i]]);
      colors.push(c.r, c.g, c.b);
    }
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.Float32BufferAttribute(points, 3));
    geometry.setAttribute('color', new THREE.Float32BufferAttribute(colors, 3));
    parents.base.add(new THREE.Line(geometry, new THREE.LineBasicMaterial({ vertexColors: true })));
  }

  const pick = data.views.pick;
  const step = 50;
  const extent = Math.max(step, Math.ceil((2.4 * pick.radius) / step) * step);
  const grid = new THREE.GridHelper(extent, extent / step, 0xa4aab3, 0xd5d9df);
  grid.rotation.x = Math.PI / 2; // GridHelper lies in its x-z plane; the floor is the base frame's x-y
  grid.position.set(
    Math.round(pick.center[0] / step) * step,
    Math.round(pick.center[1] / step) * step,
    data.floor_z
  );
  parents.base.add(grid, new THREE.AxesHelper(100));

  // --- drawing --------------------------------------------------------------------------------------
  const controls = new THREE.OrbitControls(camera, canvas);
  controls.enableDamping = false; // damping animates after the input ends: a picture would depend on timing
  controls.screenSpacePanning = true;

  const world = new THREE.Vector3();
  function placeLabels() {
    const width = canvas.clientWidth;
    const height = canvas.clientHeight;
    for (const l of labels) {
      l.ball.getWorldPosition(world).project(camera);
      const seen = world.z > -1 && world.z < 1;
      l.label.hidden = !seen;
      const x = ((world.x + 1) / 2) * width + 8;
      const y = ((1 - world.y) / 2) * height - 18;
      l.label.style.transform = 'translate(' + x.toFixed(1) + 'px,' + y.toFixed(1) + 'px)';
    }
  }
  function render() {
    renderer.render(scene, camera);
    placeLabels();
  }
  function resize() {
    const width = Math.max(1, stage.clientWidth);
    const height = Math.max(1, stage.clientHeight);
    renderer.setSize(width, height, false);
    camera.aspect = width / height;
    camera.updateProjectionMatrix();
    render();
  }
  function fit(view) {
    const eye = new THREE.Vector3().fromArray(data.eye).normalize();
    const vertical = (camera.fov * Math.PI) / 360; // half-angles of the view
    const horizontal = Math.atan(Math.tan(vertical) * camera.aspect);
    const distance = (1.08 * view.radius) / Math.sin(Math.min(vertical, horizontal));
    controls.target.fromArray(view.center);
    camera.position.copy(controls.target).addScaledVector(eye, distance);
    // Zooming is kept inside the clipping planes, so that a close look never cuts the part open.
    camera.near = view.radius / 100;
    camera.far = distance * 40;
    controls.minDistance = view.radius / 20;
    controls.maxDistance = distance * 10;
    camera.updateProjectionMatrix();
    controls.update();
    render();
  }

  // --- time -----------------------------------------------------------------------------------------
  const last = frames ? frames.t.length - 1 : 0;
  let current = 0;
  function frameAt(seconds) {
    let best = 0;
    for (let i = 1; i <= last; i++) {
      if (Math.abs(frames.t[i] - seconds) < Math.abs(frames.t[best] - seconds)) best = i;
    }
    return best;
  }
  function setFrame(i) {
    current = Math.max(0, Math.min(last, i | 0));
    if (frames) {
      parents.tool0.matrix.copy(toolPoses[current]);
      const phase = frames.phases[frames.phase[current]];
      clock.textContent =
        't = ' + frames.t[current].toFixed(2) + ' s of ' + frames.t[last].toFixed(2) + ' s · ' + phase;
    }
    parents.object.matrix.copy(objectPoses ? objectPoses[current] : objectPose);
    parents.tool0.matrixWorldNeedsUpdate = true;
    parents.object.matrixWorldNeedsUpdate = true;
    slider.value = String(current);
    root.dataset.frame = String(current);
    render();
  }

  let playing = false;
  let playStart = 0;
  let playFrom = 0;
  function stop() {
    playing = false;
    playButton.textContent = '\u25B6 play';
  }
  function tick(now) {
    if (!playing) return;
    const i = frameAt(playFrom + (now - playStart) / 1000);
    setFrame(i);
    if (i >= last) stop();
    else requestAnimationFrame(tick);
  }
  playButton.addEventListener('click', function () {
    if (!frames) return;
    if (playing) return stop();
    if (current >= last) setFrame(0);
    playing = true;
    playFrom = frames.t[current];
    playStart = performance.now();
    playButton.textContent = '\u275A\u275A pause';
    requestAnimationFrame(tick);
  });
  slider.addEventListener('input', function () {
    if (!frames) return;
    stop();
    setFrame(Number(slider.value));
    history.replaceState(null, '', '#t=' + frames.t[current].toFixed(3));
  });

  function fromFragment() {
    const match = /(?:^#|&)t=([-+0-9.eE]+)/.exec(location.hash);
    if (!match || !frames) return false;
    stop();
    setFrame(frameAt(parseFloat(match[1])));
    return true;
  }
  function showView() {
    const box = root.getBoundingClientRect();
    if (box.top < 0 || box.bottom > window.innerHeight) root.scrollIntoView();
  }
  window.addEventListener('hashchange', function () {
    if (fromFragment()) showView();
  });
  document.getElementById('view3d-fit-grasp').addEventListener('click', function () {
    fit(data.views.grasp);
  });
  document.getElementById('view3d-fit-pick').addEventListener('click', function () {
    fit(data.views.pick);
  });
  controls.addEventListener('change', render);

  resize();
  fit(data.views.grasp);
  if (!fromFragment()) setFrame(frames ? frames.initial : 0);
  else showView();
  new ResizeObserver(resize).observe(stage);
  const box = canvas.getBoundingClientRect();
  root.dataset.canvasRect = [box.left, box.top, box.width, box.height].map(Math.round).join(',');
  root.dataset.state = 'ready';
})();
