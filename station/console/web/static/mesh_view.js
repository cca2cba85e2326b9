// The 3D mesh a page was flattened from, shaded and turned with the mouse or a finger.
import {
  AmbientLight, Box3, Color, DirectionalLight, DoubleSide, Mesh, MeshStandardMaterial,
  OrbitControls, PerspectiveCamera, PLYLoader, Scene, Vector3, WebGLRenderer,
} from "/static/vendor/three/three-bundle.min.js";

let active = null;

export function showMesh(container, note, url) {
  if (active) {
    active.dispose();
    active = null;
  }
  container.replaceChildren();
  let renderer;
  try {
    renderer = new WebGLRenderer({antialias: true});
  } catch (error) {
    note.textContent = "This browser cannot draw in 3D (no WebGL): the mesh is in the bag as data/mesh.ply.";
    return;
  }
  const width = container.clientWidth || 800;
  const height = container.clientHeight || 500;
  renderer.setSize(width, height);
  container.append(renderer.domElement);
  const scene = new Scene();
  scene.background = new Color(0xf2f2f0);
  scene.add(new AmbientLight(0xffffff, 0.6));
  const sun = new DirectionalLight(0xffffff, 1.6);
  sun.position.set(0.3, -0.5, 1);
  scene.add(sun);
  const camera = new PerspectiveCamera(40, width / height, 1, 10000);
  const controls = new OrbitControls(camera, renderer.domElement);
  note.textContent = "loading the mesh…";
  new PLYLoader().load(url, (geometry) => {
    geometry.computeVertexNormals();
    const mesh = new Mesh(geometry, new MeshStandardMaterial({color: 0xe8e2d0, side: DoubleSide,
                                                             roughness: 0.8}));
    scene.add(mesh);
    const box = new Box3().setFromObject(mesh);
    const centre = box.getCenter(new Vector3());
    const size = box.getSize(new Vector3()).length();
    camera.position.set(centre.x, centre.y - size * 0.6, centre.z + size * 0.9);
    camera.up.set(0, 0, 1);
    controls.target.copy(centre);
    controls.update();
    note.textContent = `${geometry.index ? geometry.index.count / 3 : 0} triangles; drag to turn, scroll to zoom`;
  }, undefined, () => { note.textContent = "the mesh could not be loaded"; });
  let running = true;
  const draw = () => {
    if (!running) return;
    controls.update();
    renderer.render(scene, camera);
    requestAnimationFrame(draw);
  };
  draw();
  active = {dispose() { running = false; controls.dispose(); renderer.dispose(); }};
}
