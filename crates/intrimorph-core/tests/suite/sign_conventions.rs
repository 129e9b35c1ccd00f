//! Eqs. 5.1, 5.2 and 6.1 evaluated with a mesh's own intrinsic parameters
//! reproduce its outface normals, face normals and vertices: the single test
//! that catches every sign error (docs/design.md §3.7).

use crate::common::*;
use intrimorph_core::geometry::rotation::rotate;
use intrimorph_core::geometry::vector::{add, cross, norm, normalize, scale, sub, Vec3};
use intrimorph_core::parameters::IntrinsicParameters;
use intrimorph_core::{FaceId, HalfedgeId, Mesh};

fn close(a: Vec3, b: Vec3, scale_: f64) {
    let d = norm(sub(a, b));
    assert!(d <= 1e-12 * scale_, "{a:?} vs {b:?} (off by {d:e})");
}

fn check(mesh: &Mesh) {
    let c = mesh.connectivity();
    let p = IntrinsicParameters::of(mesh);
    let normals = mesh.face_normals();
    let outface = mesh.outface_normals();
    let positions = mesh.positions();
    let size = positions.iter().map(|&q| norm(q)).fold(1.0, f64::max);
    for h in 0..c.halfedge_count() {
        let h = HalfedgeId::new(h);
        let b = c.face(h).index();
        let nb = normals[b];
        // Corner at origin(h) in face b: c across prev(h), a across h.
        let incoming = c.prev(h);
        let theta = std::f64::consts::PI - p.interior_angle[h.index()];
        // Eq. 5.1: e_{b,a} = R_{N_b}(θ) e_{b,c}.
        let e_ba = rotate(nb, theta, outface[incoming.index()]);
        close(e_ba, outface[h.index()], 1.0);
        // Eq. 5.2: N_a = R_{N_b × e_{b,a}}(l_{b,a}) N_b.
        let a = c.face(c.twin(h)).index();
        let l = p.dihedral_angle[c.edge(h).index()];
        close(rotate(cross(nb, e_ba), l, nb), normals[a], 1.0);
        // Eq. 6.1 with c → b → a counter-clockwise (a after b): θ̃ = −α at b.
        let vb = positions[c.origin(h).index()];
        let vc = positions[c.origin(incoming).index()];
        let va = positions[c.target(h).index()];
        let length = p.edge_length[c.edge(h).index()];
        let alpha = p.interior_angle[h.index()];
        let e_bc = normalize(sub(vc, vb));
        close(add(vb, scale(rotate(nb, -alpha, e_bc), length)), va, size);
        // …and clockwise (a before b): θ̃ = +α.
        let e_ba_tilde = normalize(sub(va, vb));
        let back = p.edge_length[c.edge(incoming).index()];
        close(
            add(vb, scale(rotate(nb, alpha, e_ba_tilde), back)),
            vc,
            size,
        );
        // Turning angles place every edge of the face in its frame.
        let first = c.face_range(FaceId::new(b)).start;
        let u = normalize(intrimorph_core::geometry::halfedge_vector(
            c,
            positions,
            HalfedgeId::new(first),
        ));
        let direction = rotate(nb, p.turning_angle[h.index()], u);
        close(
            direction,
            normalize(intrimorph_core::geometry::halfedge_vector(c, positions, h)),
            1.0,
        );
    }
}

#[test]
fn regular_solids_reproduce_themselves() {
    check(&cube());
    check(&tetrahedron());
    check(&octahedron());
}

#[test]
fn a_non_convex_prism_reproduces_itself() {
    let mesh = l_prism(|q, z| [q[0] * 0.7 + 0.1 * z, q[1] - 0.3 * z, z * 1.3]);
    assert!(mesh.dihedral_angles().iter().any(|&l| l < 0.0));
    check(&mesh);
}

#[test]
fn a_rotated_star_shaped_mesh_reproduces_itself() {
    // An octahedron with every vertex pushed in or out by a different amount
    // and the whole turned about a skew axis: reflex edges, no symmetry.
    let base = octahedron();
    let axis = normalize([0.3, -0.8, 0.5]);
    let radii = [1.3, 0.6, 1.1, 0.9, 1.4, 0.7];
    let p: Vec<Vec3> = base
        .positions()
        .iter()
        .zip(radii)
        .map(|(&q, r)| rotate(axis, 2.1, scale(q, r)))
        .collect();
    let (o, v) = {
        let c = base.connectivity();
        let offsets: Vec<i64> = c.face_offsets().iter().map(|&x| x as i64).collect();
        let vertices: Vec<i64> = c.all_face_vertices().iter().map(|&x| x as i64).collect();
        (offsets, vertices)
    };
    let (mesh, _) = Mesh::from_csr(p, &o, &v).unwrap();
    check(&mesh);
}
