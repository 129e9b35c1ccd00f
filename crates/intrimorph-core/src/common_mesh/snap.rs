//! Smaller common meshes (docs/different-connectivity.md §5): the exact
//! overlay's M has about nine times the vertices of A and B together, most
//! of them crossings, and its crossings near a vertex make slivers. Snapping
//! moves an M vertex's point on one side onto the nearest corner of the cell
//! it lies in — a crossing at parameter s along an edge within ε of an end,
//! a point inside a face whose largest corner weight is at least 1 − ε — in
//! that image only: M_A stays on A and M_B on B, some faces collapse (the
//! thesis's degenerate elements, ch. 6.5), and M edges collapsed on both
//! sides are contracted. With ε = 1 every point snaps, which is the thesis's
//! super-graph of vertex-to-vertex maps (`--compact`; its size is about that
//! of Lemma 6.2's minimal one).
//!
//! "Nearest" is the largest barycentric weight, the same rule for a point
//! on an edge (its parameter) and inside a face, so the snapped images of
//! one convex M face walk the corners of its face in order: the image is the
//! face, an edge, or a point — except where a sliver passes by the face's
//! centre, or a snapped image is numerically flat. A face is checked on both
//! sides and, where its image is flipped or too flat to orient, or it
//! collapses on both sides (no normal to take from the other side) and does
//! not vanish by a contraction, it is repaired ("refine locally where
//! condition 4 fails"): by an edge flip whose two faces are right on both
//! sides and inside one triangle of each side's split, undone if a later
//! repair spoils it; otherwise its vertices keep their exact points there
//! (for a face collapsed on both sides, on the side that loses fewer).
//!
//! Then the whole is checked, and what fails goes back to exact points and
//! is repaired again, round after round: a needle (a vertex whose faces all
//! collapse at one end, apart from its neighbours: its direction would come
//! from approximated normals alone), the faces that contractions refused by
//! the link condition leave collapsed on both sides, and pockets (regions
//! reachable only across edges collapsed on one side, whose frames the
//! in-between would take from collapsed faces there). Each round only sends
//! points back, and the exact overlay is always valid, so it ends.

use crate::correspondence::SurfacePoint;
use crate::geometry::vector::{cross, dot, sub, Vec3};
use crate::mesh::{FaceId, Mesh, VertexId};

/// A face whose snapped image covers less than this fraction of the area of
/// the triangle it lies in counts as too flat to orient.
const FLAT: f64 = 1e-9;

/// Rounds of contraction and repair before everything is left exact.
const ROUNDS: usize = 12;

/// What snapping did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Snapping {
    /// M vertices whose point snapped to a vertex, on A and on B (after the
    /// repairs), and those that kept their exact point by a repair.
    pub snapped: [usize; 2],
    pub repaired: [usize; 2],
    /// M vertices removed by contracting edges collapsed on both sides.
    pub contracted: usize,
    /// Edges flipped to repair a face, and contraction rounds.
    pub flips: usize,
    pub rounds: usize,
}

/// One side of the common mesh: its mesh, the face each M triangle lies in
/// and its reference normal there (of the triangle of the side's
/// triangulation it lies in, on the mesh), and each M vertex's exact point.
pub struct SnapSide<'a> {
    pub mesh: &'a Mesh,
    pub homes: Vec<Home>,
    pub reference_normals: Vec<Vec3>,
    pub exact: Vec<SurfacePoint>,
}

/// Where an M triangle lies on one side: a mesh face, and the triangle of
/// its split (three of its corners).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Home {
    pub face: u32,
    pub corners: [u32; 3],
}

/// M's triangles as snapping changes them (flips), with each one's face and
/// reference normal on both sides.
#[derive(Clone)]
struct Faces {
    triangles: Vec<[u32; 3]>,
    homes: [Vec<Home>; 2],
    normals: [Vec<Vec3>; 2],
    incident: Vec<Vec<u32>>,
    /// Made by a flip (not the overlay's): checked even where exact; and
    /// the other face of its flip.
    flipped: Vec<bool>,
    partner: Vec<u32>,
}

impl Faces {
    /// The face across the edge from `a` to `b` of face `f`.
    fn across(&self, f: u32, a: u32, b: u32) -> Option<u32> {
        self.incident[a as usize].iter().copied().find(|&g| {
            g != f && {
                let t = &self.triangles[g as usize];
                (0..3).any(|k| t[k] == b && t[(k + 1) % 3] == a)
            }
        })
    }

    fn joined(&self, u: u32, v: u32) -> bool {
        self.incident[u as usize]
            .iter()
            .any(|&g| self.triangles[g as usize].contains(&v))
    }

    fn set(&mut self, f: u32, triangle: [u32; 3]) {
        for &v in &self.triangles[f as usize] {
            self.incident[v as usize].retain(|&g| g != f);
        }
        for &v in &triangle {
            self.incident[v as usize].push(f);
        }
        self.triangles[f as usize] = triangle;
        self.flipped[f as usize] = true;
    }

    /// Undoes the flip that made face `f`: it and its partner are the
    /// overlay's again.
    fn unflip(&mut self, f: u32, original: &Faces) {
        let g = self.partner[f as usize];
        for h in [f, g] {
            self.set(h, original.triangles[h as usize]);
            let k = h as usize;
            self.flipped[k] = false;
            self.partner[k] = u32::MAX;
            for s in 0..2 {
                self.homes[s][k] = original.homes[s][k];
                self.normals[s][k] = original.normals[s][k];
            }
        }
    }
}

/// The M triangles, the M vertices' points on A and on B after snapping
/// within `epsilon` (0 < ε ≤ 1; 1 snaps everything), and what it did. The
/// triangles are counter-clockwise; vertices removed by contractions are
/// gone and the rest renumbered.
pub fn snap(
    vertex_count: usize,
    triangles: Vec<[u32; 3]>,
    mut sides: [SnapSide<'_>; 2],
    epsilon: f64,
) -> (Vec<[u32; 3]>, [Vec<SurfacePoint>; 2], Snapping) {
    let targets: [Vec<Option<u32>>; 2] = [0, 1].map(|s| {
        sides[s]
            .exact
            .iter()
            .map(|p| snap_target(p, sides[s].mesh, epsilon))
            .collect()
    });
    let positions: [Vec<Vec3>; 2] = [0, 1].map(|s| {
        sides[s]
            .exact
            .iter()
            .map(|p| crate::correspondence::point_position(p, sides[s].mesh))
            .collect()
    });
    let original = Faces {
        incident: incidence(vertex_count, &triangles),
        flipped: vec![false; triangles.len()],
        partner: vec![u32::MAX; triangles.len()],
        triangles,
        homes: [0, 1].map(|s| std::mem::take(&mut sides[s].homes)),
        normals: [0, 1].map(|s| std::mem::take(&mut sides[s].reference_normals)),
    };
    let view = View {
        sides: &sides,
        targets: &targets,
        positions: &positions,
    };
    // Rounds go on from where the last one stopped: what a check finds
    // wrong goes back to exact points, and only the faces around it are
    // repaired again (a flip a repair spoils is undone by the repair).
    let mut faces = original.clone();
    let mut active: [Vec<bool>; 2] =
        [0, 1].map(|s| targets[s].iter().map(|t| t.is_some()).collect());
    let mut report = Snapping::default();
    let mut worklist: Vec<u32> = (0..faces.triangles.len() as u32).collect();
    loop {
        report.rounds += 1;
        if report.rounds > ROUNDS {
            // Give up snapping: the exact overlay is always valid.
            faces = original.clone();
            active = [vec![false; vertex_count], vec![false; vertex_count]];
            report.flips = 0;
        } else {
            repair(
                &view,
                &original,
                &mut faces,
                &mut active,
                &mut worklist,
                &mut report,
            );
        }
        let mut back: [Vec<u32>; 2] = [Vec::new(), Vec::new()];
        for (f, face) in faces.triangles.iter().enumerate() {
            let fine = view.fine(&faces, f, &active);
            for s in 0..2 {
                if !fine[s] || !view.inside(s, face, &faces.homes[s][f], &active) {
                    back[s].extend(face);
                }
            }
        }
        // A vertex whose faces all collapse on one side, at a point apart
        // from every neighbour's there, is a needle: its direction would
        // come from approximated normals alone.
        for (s, side_back) in back.iter_mut().enumerate() {
            for v in 0..vertex_count as u32 {
                let star = &faces.incident[v as usize];
                let flat = star
                    .iter()
                    .all(|&f| view.collapsed(s, &faces.triangles[f as usize], &active));
                let apart = || {
                    star.iter()
                        .flat_map(|&f| faces.triangles[f as usize])
                        .all(|u| u == v || view.image(s, u, &active) != view.image(s, v, &active))
                };
                if flat && apart() {
                    for &f in star {
                        side_back.extend(faces.triangles[f as usize]);
                    }
                }
            }
        }
        if back.iter().any(|b| !b.is_empty()) && report.rounds <= ROUNDS {
            let mut changed = false;
            for (s, vertices) in back.iter().enumerate() {
                for &v in vertices {
                    changed |= active[s][v as usize];
                    unsnap(&faces, &mut active, v, [s == 0, s == 1], &mut worklist);
                }
            }
            if !changed {
                // Wrong, with nothing left to send back: the exact overlay.
                report.rounds = ROUNDS;
            }
            continue;
        }
        let contraction = contract(&view, vertex_count, &faces.triangles, &active);
        // Faces left collapsed on both sides by contractions the link
        // condition refused: their groups go back.
        let stuck: Vec<u32> = contraction
            .faces
            .iter()
            .filter(|face| view.collapsed_on_both(face, &active))
            .flatten()
            .copied()
            .collect();
        // The frames of the in-between propagate across edges of non-zero
        // length on both sides; a region reachable only across edges that
        // collapse on one side would take its frames at that end from
        // collapsed faces. Every region but the largest goes back.
        let stuck = if stuck.is_empty() {
            pockets(&view, &contraction.faces, &active)
        } else {
            stuck
        };
        if stuck.is_empty() || report.rounds > ROUNDS {
            report.snapped = [0, 1].map(|s| active[s].iter().filter(|&&a| a).count());
            report.repaired = [0, 1]
                .map(|s| targets[s].iter().filter(|t| t.is_some()).count() - report.snapped[s]);
            return finish(&view, contraction, &active, report);
        }
        for &group in &stuck {
            for &v in &contraction.members[group as usize] {
                unsnap(&faces, &mut active, v, [true, true], &mut worklist);
            }
        }
    }
}

/// The vertices of the faces outside the largest region of faces joined
/// across edges of non-zero length on both sides (faces with no such edge —
/// a point at one end — belong to none and need none).
fn pockets(view: &View<'_, '_>, faces: &[[u32; 3]], active: &[Vec<bool>; 2]) -> Vec<u32> {
    let apart =
        |u: u32, v: u32| (0..2).all(|s| view.image(s, u, active) != view.image(s, v, active));
    let mut across = std::collections::HashMap::with_capacity(3 * faces.len());
    for (f, face) in faces.iter().enumerate() {
        for k in 0..3 {
            across.insert((face[k], face[(k + 1) % 3]), f as u32);
        }
    }
    let mut region = vec![u32::MAX; faces.len()];
    let mut sizes = Vec::new();
    for start in 0..faces.len() {
        if region[start] != u32::MAX {
            continue;
        }
        let label = sizes.len() as u32;
        let mut size = 0usize;
        let mut stack = vec![start as u32];
        region[start] = label;
        while let Some(f) = stack.pop() {
            size += 1;
            let face = faces[f as usize];
            for k in 0..3 {
                let (u, v) = (face[k], face[(k + 1) % 3]);
                if !apart(u, v) {
                    continue;
                }
                let g = across[&(v, u)] as usize;
                if region[g] == u32::MAX {
                    region[g] = label;
                    stack.push(g as u32);
                }
            }
        }
        sizes.push(size);
    }
    let largest = (0..sizes.len()).max_by_key(|&k| sizes[k]).unwrap_or(0) as u32;
    faces
        .iter()
        .zip(&region)
        .filter(|&(face, &r)| r != largest && (0..3).any(|k| apart(face[k], face[(k + 1) % 3])))
        .flat_map(|(face, _)| face.iter().copied())
        .collect()
}

/// The corner a point snaps to within `epsilon`: an edge point's nearer
/// end, a face point's heaviest corner (ties to the first).
fn snap_target(point: &SurfacePoint, mesh: &Mesh, epsilon: f64) -> Option<u32> {
    match point {
        SurfacePoint::Vertex(_) => None,
        SurfacePoint::Edge { from, to, s } => {
            let (near, distance) = if *s < 0.5 || (*s == 0.5 && from.0 < to.0) {
                (from.0, *s)
            } else {
                (to.0, 1.0 - s)
            };
            (distance <= epsilon).then_some(near)
        }
        SurfacePoint::Face { face, weights } => {
            let (k, w) =
                weights
                    .iter()
                    .enumerate()
                    .fold((0, f64::NEG_INFINITY), |best, (k, &w)| {
                        if w > best.1 {
                            (k, w)
                        } else {
                            best
                        }
                    });
            (1.0 - w <= epsilon).then(|| mesh.connectivity().face_vertices(*face)[k])
        }
    }
}

fn incidence(vertex_count: usize, triangles: &[[u32; 3]]) -> Vec<Vec<u32>> {
    let mut incident = vec![Vec::new(); vertex_count];
    for (f, triangle) in triangles.iter().enumerate() {
        for &v in triangle {
            incident[v as usize].push(f as u32);
        }
    }
    incident
}

struct View<'v, 'a> {
    sides: &'v [SnapSide<'a>; 2],
    targets: &'v [Vec<Option<u32>>; 2],
    positions: &'v [Vec<Vec3>; 2],
}

/// A vertex's image on one side, as a key: the snapped vertex, or its own
/// exact point (distinct M vertices have distinct exact points).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Image {
    Vertex(u32),
    Exact(u32),
}

impl View<'_, '_> {
    fn image(&self, s: usize, v: u32, active: &[Vec<bool>; 2]) -> Image {
        match (active[s][v as usize], &self.sides[s].exact[v as usize]) {
            (true, _) => Image::Vertex(self.targets[s][v as usize].expect("active means snapped")),
            (false, SurfacePoint::Vertex(w)) => Image::Vertex(w.0),
            (false, _) => Image::Exact(v),
        }
    }

    fn position(&self, s: usize, v: u32, active: &[Vec<bool>; 2]) -> Vec3 {
        match self.image(s, v, active) {
            Image::Vertex(w) if active[s][v as usize] => {
                self.sides[s].mesh.positions()[VertexId(w).index()]
            }
            _ => self.positions[s][v as usize],
        }
    }

    /// Calls `add` with each corner of the side's mesh that an image is a
    /// combination of, until it says stop.
    fn support(
        &self,
        s: usize,
        v: u32,
        active: &[Vec<bool>; 2],
        add: &mut impl FnMut(u32) -> bool,
    ) -> bool {
        match self.image(s, v, active) {
            Image::Vertex(w) => add(w),
            Image::Exact(_) => match &self.sides[s].exact[v as usize] {
                SurfacePoint::Vertex(w) => add(w.0),
                SurfacePoint::Edge { from, to, .. } => add(from.0) && add(to.0),
                SurfacePoint::Face { face, weights } => {
                    let corners = self.sides[s].mesh.connectivity().face_vertices(*face);
                    corners
                        .iter()
                        .zip(weights)
                        .filter(|(_, &w)| w > 0.0)
                        .all(|(&c, _)| add(c))
                }
            },
        }
    }

    /// The face's image on one side is a segment or a point: two images
    /// coincide, or all are combinations of two corners.
    fn collapsed(&self, s: usize, face: &[u32; 3], active: &[Vec<bool>; 2]) -> bool {
        let images = face.map(|v| self.image(s, v, active));
        if images[0] == images[1] || images[1] == images[2] || images[2] == images[0] {
            return true;
        }
        // Allocation-free: this runs for every face many times over.
        let mut distinct = [u32::MAX; 2];
        let mut count = 0;
        let mut add = |c: u32| {
            if distinct[..count].contains(&c) {
                return true;
            }
            if count == 2 {
                return false;
            }
            distinct[count] = c;
            count += 1;
            true
        };
        face.iter().all(|&v| self.support(s, v, active, &mut add))
    }

    /// Contracting one of the face's edges removes it: both ends have one
    /// image on both sides.
    fn vanishes(&self, face: &[u32; 3], active: &[Vec<bool>; 2]) -> bool {
        (0..3).any(|k| self.together(face[k], face[(k + 1) % 3], active))
    }

    /// `u` and `v` have one image on both sides: their edge contracts.
    fn together(&self, u: u32, v: u32, active: &[Vec<bool>; 2]) -> bool {
        (0..2).all(|s| self.image(s, u, active) == self.image(s, v, active))
    }

    fn collapsed_on_both(&self, face: &[u32; 3], active: &[Vec<bool>; 2]) -> bool {
        self.collapsed(0, face, active) && self.collapsed(1, face, active)
    }

    /// The face's image on side `s` is flipped or too flat to orient. An
    /// overlay face (not `flipped` into being) with no snapped vertex there
    /// is right by construction.
    fn misshapen(
        &self,
        s: usize,
        face: &[u32; 3],
        reference: Vec3,
        active: &[Vec<bool>; 2],
        flipped: bool,
    ) -> bool {
        let snapped = face.iter().any(|&v| active[s][v as usize]);
        if !(snapped || flipped) || self.collapsed(s, face, active) {
            return false;
        }
        let p = face.map(|v| self.position(s, v, active));
        let area = cross(sub(p[1], p[0]), sub(p[2], p[0]));
        dot(area, reference) <= FLAT * dot(reference, reference)
    }

    /// Every image of the face lies in the closure of `home`: a triangle of
    /// a mesh face's split (a non-planar polygon stands for its triangles).
    fn inside(&self, s: usize, face: &[u32; 3], home: &Home, active: &[Vec<bool>; 2]) -> bool {
        let corners = self.sides[s]
            .mesh
            .connectivity()
            .face_vertices(FaceId(home.face));
        let n = corners.len();
        let ours = |w: u32| home.corners.contains(&w);
        face.iter().all(|&v| match self.image(s, v, active) {
            Image::Vertex(w) => ours(w),
            Image::Exact(_) => match &self.sides[s].exact[v as usize] {
                SurfacePoint::Vertex(w) => ours(w.0),
                SurfacePoint::Edge { from, to, .. } => {
                    ours(from.0)
                        && ours(to.0)
                        && (0..n).any(|k| {
                            let (x, y) = (corners[k], corners[(k + 1) % n]);
                            (x, y) == (from.0, to.0) || (x, y) == (to.0, from.0)
                        })
                }
                SurfacePoint::Face { face, weights } => {
                    face.0 == home.face
                        && corners
                            .iter()
                            .zip(weights)
                            .all(|(&c, &w)| w == 0.0 || ours(c))
                }
            },
        })
    }

    /// Face `f` is as a snapped face must be: on both sides collapsed or
    /// properly turned, and not collapsed on both unless a contraction
    /// removes it.
    fn fine(&self, faces: &Faces, f: usize, active: &[Vec<bool>; 2]) -> [bool; 2] {
        let face = &faces.triangles[f];
        let flipped = faces.flipped[f];
        let mut fine =
            [0, 1].map(|s| !self.misshapen(s, face, faces.normals[s][f], active, flipped));
        if self.collapsed_on_both(face, active) && !self.vanishes(face, active) {
            // One side's exact points suffice: the side that loses fewer.
            let snapped = |s: usize| face.iter().filter(|&&v| active[s][v as usize]).count();
            fine[if snapped(0) < snapped(1) { 0 } else { 1 }] = false;
        }
        fine
    }
}

/// Sends `v`'s point back to its exact one on the chosen sides.
fn unsnap(
    faces: &Faces,
    active: &mut [Vec<bool>; 2],
    v: u32,
    sides: [bool; 2],
    worklist: &mut Vec<u32>,
) {
    for s in 0..2 {
        if sides[s] && active[s][v as usize] {
            active[s][v as usize] = false;
            worklist.extend(&faces.incident[v as usize]);
        }
    }
}

/// Repairs every face that is not fine: by flipping one of its edges where
/// both new faces are fine and inside one face on each side, otherwise by
/// sending its vertices back to their exact points on the side where it
/// fails.
fn repair(
    view: &View<'_, '_>,
    original: &Faces,
    faces: &mut Faces,
    active: &mut [Vec<bool>; 2],
    worklist: &mut Vec<u32>,
    report: &mut Snapping,
) {
    while let Some(f) = worklist.pop() {
        let fine = view.fine(faces, f as usize, active);
        let k = f as usize;
        if faces.flipped[k] {
            // A repair since the flip can have spoilt it: then the overlay's
            // two faces come back, to be repaired as they are.
            let inside =
                (0..2).all(|s| view.inside(s, &faces.triangles[k], &faces.homes[s][k], active));
            if fine != [true, true] || !inside {
                let g = faces.partner[k];
                faces.unflip(f, original);
                report.flips -= 1;
                worklist.extend([f, g]);
                continue;
            }
        }
        if fine == [true, true] {
            continue;
        }
        if flip(view, faces, f, active) {
            report.flips += 1;
            continue;
        }
        let face = faces.triangles[f as usize];
        for &v in &face {
            unsnap(faces, active, v, fine.map(|ok| !ok), worklist);
        }
    }
}

/// Flips an edge of face `f` where that makes both faces fine.
fn flip(view: &View<'_, '_>, faces: &mut Faces, f: u32, active: &[Vec<bool>; 2]) -> bool {
    let face = faces.triangles[f as usize];
    for k in 0..3 {
        let (a, b, c) = (face[k], face[(k + 1) % 3], face[(k + 2) % 3]);
        let Some(g) = faces.across(f, a, b) else {
            continue;
        };
        // Only the overlay's faces flip, so that a flip can be undone.
        if faces.flipped[f as usize] || faces.flipped[g as usize] {
            continue;
        }
        let other = faces.triangles[g as usize];
        let z = *other
            .iter()
            .find(|&&x| x != a && x != b)
            .expect("a triangle has a third corner");
        if z == c || faces.joined(c, z) {
            continue;
        }
        // Each side's home: of the old face not collapsed there.
        let keep = |s: usize| -> usize {
            if view.collapsed(s, &face, active) {
                g as usize
            } else {
                f as usize
            }
        };
        let homes = [0, 1].map(|s| faces.homes[s][keep(s)]);
        let normals = [0, 1].map(|s| faces.normals[s][keep(s)]);
        let new = [[a, z, c], [z, b, c]];
        let good = new.iter().all(|t| {
            let both = view.collapsed_on_both(t, active) && !view.vanishes(t, active);
            !both
                && (0..2).all(|s| {
                    view.inside(s, t, &homes[s], active)
                        && !view.misshapen(s, t, normals[s], active, true)
                })
        });
        if !good {
            continue;
        }
        faces.set(f, new[0]);
        faces.set(g, new[1]);
        faces.partner[f as usize] = g;
        faces.partner[g as usize] = f;
        for s in 0..2 {
            for h in [f, g] {
                faces.homes[s][h as usize] = homes[s];
                faces.normals[s][h as usize] = normals[s];
            }
        }
        return true;
    }
    false
}

/// M after contracting the edges collapsed on both sides where the link
/// condition allows: each survivor's group of contracted vertices, and the
/// faces over survivors.
struct Contraction {
    survivors: Vec<u32>,
    members: Vec<Vec<u32>>,
    faces: Vec<[u32; 3]>,
}

fn contract(
    view: &View<'_, '_>,
    vertex_count: usize,
    triangles: &[[u32; 3]],
    active: &[Vec<bool>; 2],
) -> Contraction {
    let mut rings = super::coarse_to_fine::rings_of_triangles(vertex_count, triangles);
    let mut members: Vec<Vec<u32>> = (0..vertex_count as u32).map(|v| vec![v]).collect();
    let mut alive = vec![true; vertex_count];
    let mut progress = true;
    while progress {
        progress = false;
        for v in 0..vertex_count as u32 {
            if !alive[v as usize] {
                continue;
            }
            // Into a lower index, so that A's vertices stay first, in order.
            let Some(u) = rings[v as usize].iter().copied().find(|&u| {
                u < v
                    && view.together(u, v, active)
                    && super::coarse_to_fine::collapsible(&rings, v, u)
            }) else {
                continue;
            };
            let ring = super::coarse_to_fine::rotated_to(&rings[v as usize], u);
            super::coarse_to_fine::collapse(&mut rings, v, &ring);
            alive[v as usize] = false;
            let moved = std::mem::take(&mut members[v as usize]);
            members[u as usize].extend(moved);
            progress = true;
        }
    }
    let survivors: Vec<u32> = (0..vertex_count as u32)
        .filter(|&v| alive[v as usize])
        .collect();
    let mut faces = Vec::new();
    for &v in &survivors {
        let ring = &rings[v as usize];
        for k in 0..ring.len() {
            let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
            if v < a && v < b {
                faces.push([v, a, b]);
            }
        }
    }
    Contraction {
        survivors,
        members,
        faces,
    }
}

fn finish(
    view: &View<'_, '_>,
    contraction: Contraction,
    active: &[Vec<bool>; 2],
    mut report: Snapping,
) -> (Vec<[u32; 3]>, [Vec<SurfacePoint>; 2], Snapping) {
    let vertex_count = view.positions[0].len();
    report.contracted = vertex_count - contraction.survivors.len();
    let mut index = vec![u32::MAX; vertex_count];
    for (k, &v) in contraction.survivors.iter().enumerate() {
        index[v as usize] = k as u32;
    }
    let faces = contraction
        .faces
        .iter()
        .map(|f| f.map(|v| index[v as usize]))
        .collect();
    let points = [0, 1].map(|s| {
        contraction
            .survivors
            .iter()
            .map(|&v| match view.image(s, v, active) {
                Image::Vertex(w) => SurfacePoint::Vertex(VertexId(w)),
                Image::Exact(_) => view.sides[s].exact[v as usize].clone(),
            })
            .collect()
    });
    (faces, points, report)
}

/// Each M triangle's home on one side and its reference normal: of the
/// triangle of the side's sphere triangulation it lies in, placed on the
/// mesh (the Steiner vertex at its start triangle's centroid, its
/// triangles standing for the start triangle).
pub fn references(
    mesh: &Mesh,
    embedding: &super::embedding::SphereEmbedding,
    containing: impl Iterator<Item = u32>,
) -> (Vec<Home>, Vec<Vec3>) {
    let place = embedding.placement(mesh.positions());
    let (start, _) = embedding.start_corners();
    containing
        .map(|t| {
            let triangle = embedding.triangles[t as usize];
            let p = triangle.map(&place);
            let corners = if triangle.contains(&embedding.steiner) {
                start
            } else {
                triangle
            };
            let home = Home {
                face: embedding.source_face[t as usize],
                corners,
            };
            (home, cross(sub(p[1], p[0]), sub(p[2], p[0])))
        })
        .unzip()
}
