// The cell in 3D (three.js): the boat, the tube, the arm at its joints, the last scan's points
// coloured by height, the detections as cylinders coloured by posture with their ranks, and the
// grasp being made. Units: mm in the robot's base frame, z up.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

export const POSTURE_COLOURS = { standing: 0x4f8ef7, lying: 0x46c37b, slanted: 0xf28b34 };

// KUKA A B C (deg) as three's rotation: R = Rz(A) Ry(B) Rx(C).
function applyPose(object, pose) {
  const [x, y, z] = pose.xyz_mm;
  const [a, b, c] = pose.abc_deg.map((d) => (d * Math.PI) / 180);
  object.position.set(x, y, z);
  object.rotation.set(c, b, a, 'ZYX');
}

// A grey for t in [0, 1], dark at the floor to white above (the detections carry the colour).
function heightColour(t, out) {
  const stops = [[0.22, 0.24, 0.28], [0.45, 0.5, 0.62], [0.78, 0.8, 0.86], [1, 1, 1]];
  const u = Math.min(0.999, Math.max(0, t)) * (stops.length - 1);
  const i = Math.floor(u);
  const f = u - i;
  for (let k = 0; k < 3; ++k) out[k] = stops[i][k] + (stops[i + 1][k] - stops[i][k]) * f;
}

function rankSprite(text) {
  const canvas = document.createElement('canvas');
  canvas.width = 64;
  canvas.height = 32;
  const g = canvas.getContext('2d');
  g.font = 'bold 22px sans-serif';
  g.textAlign = 'center';
  g.textBaseline = 'middle';
  g.lineWidth = 4;
  g.strokeStyle = '#000';
  g.strokeText(text, 32, 16);
  g.fillStyle = '#fff';
  g.fillText(text, 32, 16);
  const texture = new THREE.CanvasTexture(canvas);
  const sprite = new THREE.Sprite(new THREE.SpriteMaterial({ map: texture, depthTest: false }));
  sprite.scale.set(22, 11, 1);
  sprite.renderOrder = 10;
  return sprite;
}

export class View3D {
  constructor(container) {
    this.container = container;
    this.renderer = new THREE.WebGLRenderer({ antialias: false, powerPreference: 'high-performance' });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 1.5));
    container.prepend(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x14171c);
    this.camera = new THREE.PerspectiveCamera(35, 1, 5, 10000);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(1450, -750, 900);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.target.set(620, 150, 120);
    this.controls.update();
    // Drawn when something changed or the view is moved, not 60 times a second: on the cell PC
    // the page must not take a core from the cell.
    this.dirty = true;
    this.controls.addEventListener('change', () => { this.dirty = true; });
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x303040, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.4);
    sun.position.set(500, -800, 2000);
    this.scene.add(sun);
    const grid = new THREE.GridHelper(2000, 20, 0x39404c, 0x272c35);
    grid.rotation.x = Math.PI / 2;
    this.scene.add(grid);
    this.scene.add(new THREE.AxesHelper(200));
    this.arm = new THREE.Group();
    this.scene.add(this.arm);
    this.detectionGroup = new THREE.Group();
    this.scene.add(this.detectionGroup);
    this.cloud = null;
    this.grasp = null;
    this.pickingRank = 0;
    this.pellet = { diameter_mm: 12, length_mm: 14 };
    this.frames = 0;
    this.resize();
    new ResizeObserver(() => this.resize()).observe(container);
    this.spinning = false;
    this.interacting = false;
    this.controls.addEventListener('start', () => { this.interacting = true; });
    this.controls.addEventListener('end', () => { this.interacting = false; });
    // Updates from the cell (the arm's poses come at up to 20 Hz) are drawn at most 12 times a
    // second; the view follows the operator's hand at the display's rate.
    let last = 0;
    const loop = (now) => {
      if (this.spinning) this.controls.update();
      const moving = this.spinning || this.interacting;
      if ((this.dirty && now - last > 80) || moving) {
        this.renderer.render(this.scene, this.camera);
        ++this.frames;
        this.dirty = false;
        last = now;
      }
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  // Turns the view about its target (as an operator dragging it would) for `ms`, drawing every
  // frame; resolves with the frames drawn per second.
  measureFps(ms) {
    this.controls.autoRotate = true;
    this.controls.autoRotateSpeed = 6;
    this.spinning = true;
    const f0 = this.frames;
    const t0 = performance.now();
    return new Promise((done) => setTimeout(() => {
      this.spinning = false;
      this.controls.autoRotate = false;
      done(((this.frames - f0) * 1000) / (performance.now() - t0));
    }, ms));
  }

  resize() {
    const w = Math.max(1, this.container.clientWidth);
    const h = Math.max(1, this.container.clientHeight);
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.dirty = true;
  }

  setCell(cell) {
    this.dirty = true;
    if (this.cellGroup) this.scene.remove(this.cellGroup);
    const g = new THREE.Group();
    this.pellet = cell.pellet;
    const b = cell.boat;
    const boat = new THREE.Group();
    applyPose(boat, b.pose);
    const metal = new THREE.MeshStandardMaterial({ color: 0x8c939e, metalness: 0.6, roughness: 0.45,
      transparent: true, opacity: 0.55 });
    const L = b.interior_length_mm, W = b.interior_width_mm, H = b.wall_height_mm;
    const T = b.wall_thickness_mm;
    const floor = new THREE.Mesh(new THREE.BoxGeometry(L + 2 * T, W + 2 * T, T), metal);
    floor.position.z = -T / 2;
    boat.add(floor);
    const walls = [
      [L + 2 * T, T, 0, (W + T) / 2], [L + 2 * T, T, 0, -(W + T) / 2],
      [T, W, (L + T) / 2, 0], [T, W, -(L + T) / 2, 0]];
    for (const [sx, sy, x, y] of walls) {
      const wall = new THREE.Mesh(new THREE.BoxGeometry(sx, sy, H), metal);
      wall.position.set(x, y, H / 2);
      boat.add(wall);
    }
    g.add(boat);
    this.boatFloorZ = b.pose.xyz_mm[2];
    const t = cell.tube;
    const tube = new THREE.Group();
    applyPose(tube, t.pose);
    const r = t.inner_diameter_mm / 2;
    const bore = new THREE.CylinderGeometry(r + 2, r + 2, t.length_mm, 32, 1, true);
    bore.rotateX(Math.PI / 2);
    bore.translate(0, 0, -t.length_mm / 2);
    tube.add(new THREE.Mesh(bore, new THREE.MeshStandardMaterial({ color: 0xc9ccd2, metalness: 0.8,
      roughness: 0.25, side: THREE.DoubleSide, transparent: true, opacity: 0.7 })));
    const rim = new THREE.Mesh(new THREE.TorusGeometry(r + 2, 1.2, 8, 40),
      new THREE.MeshBasicMaterial({ color: 0xf2b134 }));
    tube.add(rim);
    g.add(tube);
    this.tubeMouth = new THREE.Vector3(...t.pose.xyz_mm);
    this.cellGroup = g;
    this.scene.add(g);
    // Looking at the boat and the tube from the front right, the arm's last links in view.
    const target = new THREE.Vector3(0.7 * b.pose.xyz_mm[0] + 0.3 * t.pose.xyz_mm[0],
      0.7 * b.pose.xyz_mm[1] + 0.3 * t.pose.xyz_mm[1], b.pose.xyz_mm[2] + 40);
    this.camera.position.copy(target).add(new THREE.Vector3(560, -720, 640));
    this.controls.target.copy(target);
    this.controls.update();
    this.rodRadius = (cell.gripper?.rod_diameter_mm ?? 10) / 2;
  }

  // frames_mm: the base, the axes' frames and the flange, then the TCP.
  setRobot(robot) {
    this.dirty = true;
    const pts = robot.frames_mm.map((p) => new THREE.Vector3(...p));
    if (!this.armParts) {
      this.armParts = { links: [], joints: [] };
      const linkMat = new THREE.MeshStandardMaterial({ color: 0xf28b34, metalness: 0.2, roughness: 0.6 });
      const jointMat = new THREE.MeshStandardMaterial({ color: 0x2b2f36, metalness: 0.3, roughness: 0.5 });
      const unit = new THREE.CylinderGeometry(1, 1, 1, 20);
      for (let i = 0; i + 1 < pts.length; ++i) {
        const m = new THREE.Mesh(unit, i === pts.length - 2 ? new THREE.MeshLambertMaterial({ color: 0xd0d4da }) : linkMat);
        this.arm.add(m);
        this.armParts.links.push(m);
      }
      const ball = new THREE.SphereGeometry(1, 16, 12);
      for (let i = 0; i < pts.length; ++i) {
        const m = new THREE.Mesh(ball, jointMat.clone());
        this.arm.add(m);
        this.armParts.joints.push(m);
      }
    }
    const up = new THREE.Vector3(0, 1, 0);
    const last = pts.length - 2;
    this.armParts.links.forEach((m, i) => {
      const a = pts[i], b = pts[i + 1];
      const d = new THREE.Vector3().subVectors(b, a);
      const len = d.length();
      m.visible = len > 1;
      if (!m.visible) return;
      const radius = i === last ? this.rodRadius ?? 5 : i === 0 ? 70 : i < 3 ? 55 : 38;
      m.scale.set(radius, len, radius);
      m.position.copy(a).addScaledVector(d, 0.5);
      m.quaternion.setFromUnitVectors(up, d.normalize());
    });
    this.armParts.joints.forEach((m, i) => {
      const radius = i === pts.length - 1 ? 6 : i < 3 ? 70 : 45;
      m.scale.setScalar(radius);
      m.position.copy(pts[i]);
      if (i === pts.length - 1) m.material.color.set(robot.vacuum ? 0x46c37b : 0xe5534b);
    });
  }

  // Positions: x y z (mm) per point.
  setCloud(positions) {
    this.dirty = true;
    if (this.cloud) {
      this.scene.remove(this.cloud);
      this.cloud.geometry.dispose();
    }
    const n = positions.length / 3;
    const colours = new Float32Array(positions.length);
    const floor = this.boatFloorZ ?? 0;
    const span = 2.5 * Math.max(this.pellet.diameter_mm, this.pellet.length_mm);
    const c = [0, 0, 0];
    for (let i = 0; i < n; ++i) {
      heightColour((positions[3 * i + 2] - floor) / span, c);
      colours.set(c, 3 * i);
    }
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
    geometry.setAttribute('color', new THREE.BufferAttribute(colours, 3));
    this.cloud = new THREE.Points(geometry, new THREE.PointsMaterial({ size: 1.6, vertexColors: true,
      sizeAttenuation: true }));
    this.scene.add(this.cloud);
  }

  setDetections(items) {
    this.dirty = true;
    for (const child of [...this.detectionGroup.children]) {
      this.detectionGroup.remove(child);
      child.traverse((o) => {
        if (o.material) {
          if (o.material.map) o.material.map.dispose();
          o.material.dispose();
        }
      });
    }
    const r = this.pellet.diameter_mm / 2;
    const geometry = this.pelletGeometry ?? new THREE.CylinderGeometry(r, r, this.pellet.length_mm, 24);
    this.pelletGeometry = geometry;
    const up = new THREE.Vector3(0, 1, 0);
    this.detectionMeshes = new Map();
    for (const d of items) {
      const mesh = new THREE.Mesh(geometry, new THREE.MeshStandardMaterial({
        color: POSTURE_COLOURS[d.posture] ?? 0xaaaaaa, roughness: 0.5 }));
      mesh.position.set(...d.centre_mm);
      mesh.quaternion.setFromUnitVectors(up, new THREE.Vector3(...d.axis).normalize());
      const holder = new THREE.Group();
      holder.add(mesh);
      if (d.rank <= 25) {
        const label = rankSprite(String(d.rank));
        label.position.set(d.centre_mm[0], d.centre_mm[1], d.centre_mm[2] + 16);
        holder.add(label);
      }
      this.detectionGroup.add(holder);
      this.detectionMeshes.set(d.rank, mesh);
    }
    this.highlight(this.pickingRank);
  }

  highlight(rank) {
    this.dirty = true;
    this.pickingRank = rank;
    if (!this.detectionMeshes) return;
    for (const [k, mesh] of this.detectionMeshes) {
      const on = k === rank;
      mesh.material.emissive?.set(on ? 0xf2b134 : 0x000000);
      mesh.scale.setScalar(on ? 1.2 : 1);
    }
  }

  setGrasp(g) {
    this.dirty = true;
    if (this.grasp) this.scene.remove(this.grasp);
    const from = new THREE.Vector3(...g.approach_from_mm);
    const to = new THREE.Vector3(...g.grasp_mm);
    const d = new THREE.Vector3().subVectors(to, from);
    this.grasp = new THREE.ArrowHelper(d.clone().normalize(), from, d.length(), 0xf2b134, 10, 6);
    this.scene.add(this.grasp);
    this.highlight(g.rank);
  }
}
