// The 3D view of one frame: three.js instanced spheres (one InstancedMesh), the cone, the waterline.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const PALETTE = [0x2563eb, 0xdc2626, 0x16a34a, 0x9333ea, 0xea580c, 0x0891b2, 0xca8a04, 0xdb2777, 0x4b5563, 0x65a30d];

export class FrameView {
  constructor(canvas) {
    this.canvas = canvas;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x0b1220);
    this.camera = new THREE.PerspectiveCamera(40, 1, 0.1, 5000);
    this.camera.up.set(0, 0, 1); // the DEM frame is z-up
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.addEventListener("change", () => this.render());
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x334155, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(-30, -50, 80);
    this.scene.add(sun);
    this.mesh = null; this.cone = null; this.water = null; this.framed = false;
    new ResizeObserver(() => this.resize()).observe(canvas);
    this.resize();
  }

  resize() {
    const w = this.canvas.clientWidth || 800, hgt = this.canvas.clientHeight || 460;
    this.renderer.setSize(w, hgt, false);
    this.camera.aspect = w / hgt;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  render() { this.renderer.render(this.scene, this.camera); }

  // frame: the JSON of GET /cases/{id}/frames/{k}; mode: "height" | "fragment" | "bonds";
  // maxBonds: the sheet's most bonds a particle (6 in one layer, 12 in several), the bonds colour's top.
  // Returns what the legend needs: {zmin, zmax, maxBonds, scale_m}.
  show(frame, mode = "height", maxBonds = 0) {
    const n = frame.particles, p = frame.position_m;
    if (!this.mesh || this.mesh.count !== n) {
      if (this.mesh) { this.scene.remove(this.mesh); this.mesh.geometry.dispose(); }
      const geo = new THREE.SphereGeometry(1, 14, 10);
      const mat = new THREE.MeshStandardMaterial({ roughness: 0.6, metalness: 0.0 });
      this.mesh = new THREE.InstancedMesh(geo, mat, n);
      this.scene.add(this.mesh);
    }
    const m = new THREE.Matrix4(), q = new THREE.Quaternion(), s = new THREE.Vector3(), v = new THREE.Vector3();
    let zmin = Infinity, zmax = -Infinity;
    for (let i = 0; i < n; i++) { const z = p[3 * i + 2]; if (z < zmin) zmin = z; if (z > zmax) zmax = z; }
    maxBonds = maxBonds || Math.max(1, ...frame.bond_count);
    const c = new THREE.Color();
    const box = new THREE.Box3();
    for (let i = 0; i < n; i++) {
      const r = frame.radius_m[i];
      v.set(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
      s.set(r, r, r);
      m.compose(v, q, s);
      this.mesh.setMatrixAt(i, m);
      box.expandByPoint(v);
      if (mode === "fragment") c.setHex(PALETTE[frame.fragment[i] % PALETTE.length]);
      else if (mode === "bonds") c.setHSL(0.0 + 0.62 * (frame.bond_count[i] / maxBonds), 0.75, 0.5);
      else c.setHSL(0.66 - 0.66 * ((p[3 * i + 2] - zmin) / Math.max(1e-9, zmax - zmin)), 0.8, 0.5);
      this.mesh.setColorAt(i, c);
    }
    this.mesh.instanceMatrix.needsUpdate = true;
    if (this.mesh.instanceColor) this.mesh.instanceColor.needsUpdate = true;
    this.mesh.computeBoundingSphere();
    this.showCone(frame.cone, box);
    if (!this.framed) {
      this.showScale(box);
      this.frameView(box, frame.cone);
    }
    this.render();
    return { zmin, zmax, maxBonds, scale_m: this.scale_m };
  }

  // A white ruler on the waterline along x at the sheet's near side, of a round length (the legend
  // says how long): the scale of the view.
  showScale(box) {
    const size = new THREE.Vector3(); box.getSize(size);
    const raw = 0.25 * Math.max(size.x, 1), pow = 10 ** Math.floor(Math.log10(raw));
    this.scale_m = [1, 2, 5, 10].map((k) => k * pow).filter((v) => v <= raw).pop() || pow;
    const y = box.min.y - 0.04 * Math.max(size.y, 1), x0 = box.min.x + 0.05 * size.x;
    const geo = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(x0, y, 0.05), new THREE.Vector3(x0 + this.scale_m, y, 0.05)]);
    this.scene.add(new THREE.Line(geo, new THREE.LineBasicMaterial({ color: 0xffffff })));
  }

  showCone(cone, box) {
    if (!cone || !cone.waterline_diameter_m) return;
    if (!this.cone) {
      const R = cone.waterline_diameter_m / 2, tan = (d) => Math.tan((d * Math.PI) / 180);
      const pts = [];
      const below = cone.depth_below_m || 0, above = cone.height_above_m || 0;
      pts.push(new THREE.Vector2(0, -below));
      pts.push(new THREE.Vector2(R + below / tan(cone.slope_deg), -below));
      pts.push(new THREE.Vector2(R, 0));
      let r = R, z = 0;
      const up = cone.upper_slope_deg && cone.upper_start_m != null ? Math.min(cone.upper_start_m, above) : above;
      r = Math.max(0.05, R - up / tan(cone.slope_deg)); z = up; pts.push(new THREE.Vector2(r, z));
      if (z < above) { r = Math.max(0.05, r - (above - z) / tan(cone.upper_slope_deg)); pts.push(new THREE.Vector2(r, above)); }
      pts.push(new THREE.Vector2(0, above));
      const geo = new THREE.LatheGeometry(pts, cone.facets || 12);
      geo.rotateX(Math.PI / 2); // lathe axis y -> z
      const mat = new THREE.MeshStandardMaterial({ color: 0x9ca3af, roughness: 0.8, flatShading: true, transparent: true, opacity: 0.85 });
      this.cone = new THREE.Mesh(geo, mat);
      this.scene.add(this.cone);
      const size = new THREE.Vector3(); box.getSize(size);
      const wgeo = new THREE.PlaneGeometry(size.x + 4 * R + 20, size.y + 4 * R + 20);
      this.water = new THREE.Mesh(wgeo, new THREE.MeshBasicMaterial({ color: 0x1e3a8a, transparent: true, opacity: 0.25, side: THREE.DoubleSide, depthWrite: false }));
      this.scene.add(this.water);
    }
    const [x, y] = cone.position_m;
    this.cone.position.set(x, y, 0);
    const ctr = new THREE.Vector3(); box.getCenter(ctr);
    this.water.position.set((ctr.x + x) / 2, ctr.y, 0);
  }

  // The first view: at the contact zone (where the cone's face meets the ice, on the waterline), from
  // the open water the cone came through, raised and off to the side so that the cone does not hide
  // the pile on its face. Without a cone: the whole sheet.
  frameView(box, cone) {
    const ctr = new THREE.Vector3(), size = new THREE.Vector3();
    box.getCenter(ctr); box.getSize(size);
    let d = Math.max(size.x, size.y, 5);
    if (cone && cone.waterline_diameter_m && this.cone) {
      const R = cone.waterline_diameter_m / 2;
      ctr.set(cone.position_m[0] + R, cone.position_m[1], 0);
      d = Math.min(d, Math.max(8 * R, 25));
      this.camera.position.set(ctr.x - 0.55 * d, ctr.y - 0.85 * d, 0.6 * d);
    } else {
      this.camera.position.set(ctr.x - 0.55 * d, ctr.y - 0.75 * d, ctr.z + 0.5 * d);
    }
    this.controls.target.copy(ctr);
    this.camera.near = d / 200; this.camera.far = d * 50; this.camera.updateProjectionMatrix();
    this.controls.update();
    this.framed = true;
  }

  // the share of pixels that differ from the background (the tests read it)
  nonBackgroundFraction() {
    const gl = this.renderer.getContext();
    const w = gl.drawingBufferWidth, hh = gl.drawingBufferHeight;
    const px = new Uint8Array(w * hh * 4);
    gl.readPixels(0, 0, w, hh, gl.RGBA, gl.UNSIGNED_BYTE, px);
    let diff = 0;
    for (let i = 0; i < px.length; i += 4) {
      if (Math.abs(px[i] - 11) + Math.abs(px[i + 1] - 18) + Math.abs(px[i + 2] - 32) > 24) diff++;
    }
    return diff / (w * hh);
  }
}
