//! The thesis's chapter 5 schemes (docs/design.md §4.3): the in-between rebuilt
//! from the FAG interpolation's face normals plus one scalar per face.
//!
//! * **`fag-edi`** (connected EDI, ch. 5.3): the perpendicular distance μ_i
//!   of every face from the centre of gravity (the volume centroid) is
//!   lerped (Eq. 5.7), and so is the centre c. Face i lies in the plane
//!   `N_i(t) · x = μ_i(t) + N_i(t) · c(t)`; each vertex is the point nearest
//!   the planes of its faces in least squares — exact where three faces
//!   meet, and off some of them where more do. That residual is the vertex
//!   *defect* of the thesis's Fig. 5.7, reported by [`Interpolator::defects`].
//! * **`fag-egi`** (connected EGI, ch. 5.4; the thesis's text is missing from
//!   our copy, this is our definition): the face areas are lerped instead,
//!   and the plane offsets are found by damped Gauss–Newton, started from the
//!   EDI offsets, so that the polyhedron made by those planes (vertices
//!   placed as above) has the interpolated areas. A face's area is that of
//!   its vertex polygon projected on its plane, `½ N · Σ x_k × x_{k+1}`.
//!   Theorem 4.1 (uniqueness for convex faces) is why the answer is the
//!   shape; faces must be convex at both ends. Lerped areas on interpolated
//!   normals break Minkowski's condition Σ A N = 0 (no closed polyhedron has
//!   them), so they are first closed by the smallest relative change, which
//!   is reported with the fit's residual.
//!
//! Both need every vertex fixed by its planes: at both ends the normals of
//! a vertex's faces must span space (three independent directions). A vertex
//! inside a flat region is refused at plan time with a clear error.
//!
//! The normals come from either form of the FAG interpolation (the thesis's
//! rule or the frame form; `PlanOptions::normals`). The result is placed by
//! its volume centroid at the lerp of the ends', as every solve-based method
//! here, so identity, both invariances and exact ends hold.

use super::keyframes::{KeyPlacement, KeyScalar};
use super::two_phase::{self, TwoPhaseForm, TwoPhasePlan};
use super::FACE_SPAN_TOLERANCE;
use super::{mean, Defects, Method, MorphPair, Plan};
use crate::geometry::face_distances;
use crate::geometry::vector::{add, cross, dot, scale, sub, Vec3};
use crate::mesh::{Connectivity, FaceId, MeshError, VertexId};
use crate::parameters::{MorphSequence, ScalarPath, Scale};
use crate::solve::cholesky::SparseCholesky;
use dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::matmul::{
    sparse_sparse_matmul_numeric, sparse_sparse_matmul_numeric_scratch,
    sparse_sparse_matmul_symbolic, SparseMatMulInfo,
};
use faer::sparse::{SparseColMatMut, SparseColMatRef, SymbolicSparseColMat};
use faer::{Accum, Mat, Par};
use std::sync::Arc;

/// Which scalar each face carries besides its normal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaceScalar {
    /// Distance from the centre of gravity: the connected EDI.
    Distance,
    /// Area: the connected EGI.
    Area,
}

/// Gauss–Newton limits of `fag-egi`.
const AREA_ITERATIONS: usize = 40;
/// Relative decrease of the squared residual below which the fit has settled.
const SETTLED: f64 = 1e-9;
/// Relative area residual at which the iteration stops.
const AREA_TOLERANCE: f64 = 1e-12;
/// Largest relative area residual reported as converged even when the fit
/// has not settled.
pub const AREA_CONVERGED: f64 = 1e-8;
/// Largest relative area residual of a settled fit reported as converged:
/// beyond it the least-squares minimum is no answer (seen where many faces
/// meet at a vertex and the planes cannot close: the fit drifts far from the
/// EDI start), and the caller is told.
pub const AREA_SETTLED: f64 = 1e-3;
/// Levenberg–Marquardt damping relative to the mean diagonal of JᵀJ: the
/// areas do not change when every plane moves by one translation, so JᵀJ is
/// singular along three directions; the damping only picks the shortest step.
const AREA_DAMPING: f64 = 1e-9;
/// Tikhonov term of the per-vertex plane fit, relative to the trace: keeps a
/// nearly degenerate in-between (never an end: those are checked) finite.
const FIT_REGULARISATION: f64 = 1e-14;

pub struct PlanePlan {
    scalar: FaceScalar,
    connectivity: Arc<Connectivity>,
    normals: TwoPhasePlan,
    /// Per face along the keys: μ (EDI); for EGI also the area (empty for
    /// EDI).
    distance: ScalarPath,
    area: ScalarPath,
    /// The faces of every vertex (CSR).
    vertex_face_offsets: Vec<u32>,
    vertex_faces: Vec<u32>,
    areas: Option<AreaSolve>,
    keys: KeyPlacement,
    mean_edge_length: KeyScalar,
}

/// The pattern of the EGI Gauss–Newton: J (faces × faces: area of f against
/// offset of g, nonzero where g touches a vertex of f) stored by rows as the
/// columns of Jᵀ, its transpose's layout, JᵀJ and its symbolic Cholesky.
struct AreaSolve {
    /// Jᵀ: column f lists the faces g that touch a vertex of f.
    jacobian_t: SymbolicSparseColMat<usize>,
    /// J (column g lists the faces f) and, per entry of Jᵀ, its place in J.
    jacobian: SymbolicSparseColMat<usize>,
    transpose_place: Vec<u32>,
    /// Per corner (half-edge) of every face and per face of its vertex, the
    /// entry of Jᵀ it adds to (in the order of the vertex's face list).
    corner_entries: Vec<u32>,
    corner_offsets: Vec<u32>,
    normal: SymbolicSparseColMat<usize>,
    product: SparseMatMulInfo,
    diagonal: Vec<u32>,
    cholesky: SparseCholesky,
}

pub struct Scratch {
    normals_scratch: two_phase::Scratch,
    normals: Vec<Vec3>,
    /// Per face, its plane's distance from `centre`.
    offsets: Vec<f64>,
    centre: Vec3,
    /// Per vertex: the inverse of its (regularised) normal matrix.
    inverse: Vec<[f64; 6]>,
    area: Option<AreaScratch>,
}

struct AreaScratch {
    target: Vec<f64>,
    residual: Vec<f64>,
    trial_offsets: Vec<f64>,
    trial: Vec<Vec3>,
    jacobian_t: Vec<f64>,
    jacobian: Vec<f64>,
    normal: Vec<f64>,
    factor: Vec<f64>,
    rhs: Mat<f64>,
    stack: MemBuffer,
    /// The last evaluation's largest relative area residual, and the largest
    /// relative change that closed the lerped areas.
    worst: f64,
    correction: f64,
    /// Whether the fit met its tolerance or settled at a least-squares minimum.
    settled: bool,
}

impl PlanePlan {
    pub fn new(
        pair: &MorphPair,
        scalar: FaceScalar,
        form: TwoPhaseForm,
    ) -> Result<PlanePlan, MeshError> {
        PlanePlan::through(&MorphSequence::of_pair(pair), scalar, form)
    }

    /// The plan through every key of `sequence` (two keys: the pair's): the
    /// normals from the two-phase plan through the keys, the face scalars
    /// along their splines; every key must meet the method's conditions.
    pub fn through(
        sequence: &MorphSequence,
        scalar: FaceScalar,
        form: TwoPhaseForm,
    ) -> Result<PlanePlan, MeshError> {
        let connectivity = sequence.connectivity().clone();
        let c = &*connectivity;
        let method = match scalar {
            FaceScalar::Distance => Method::FagEdi,
            FaceScalar::Area => Method::FagEgi,
        };
        let (vertex_face_offsets, vertex_faces) = vertex_face_lists(c);
        let keys = sequence.keys();
        for (j, mesh) in keys.iter().enumerate() {
            let side = match (keys.len(), j) {
                (2, 0) => "A".to_string(),
                (2, _) => "B".to_string(),
                _ => format!("key {j}"),
            };
            check_vertices_fixed(
                method,
                &side,
                mesh.face_normals(),
                &vertex_face_offsets,
                &vertex_faces,
            )?;
            if scalar == FaceScalar::Area {
                check_convex_faces(method, &side, c, mesh.positions(), mesh.face_normals())?;
            }
        }
        let times = sequence.times();
        let distances = sequence.per_key(|mesh| {
            face_distances(c, mesh.positions(), mesh.face_normals(), mesh.centroid())
        });
        let area = match scalar {
            FaceScalar::Distance => ScalarPath::default(),
            FaceScalar::Area => ScalarPath::through(
                times,
                &sequence.per_key(|mesh| mesh.face_areas().to_vec()),
                Scale::Logarithmic,
            ),
        };
        let areas = (scalar == FaceScalar::Area)
            .then(|| AreaSolve::new(c, &vertex_face_offsets, &vertex_faces));
        Ok(PlanePlan {
            scalar,
            connectivity: connectivity.clone(),
            normals: TwoPhasePlan::normals_only(sequence, form),
            distance: ScalarPath::through(times, &distances, Scale::Limited),
            area,
            vertex_face_offsets,
            vertex_faces,
            areas,
            keys: KeyPlacement::new(sequence),
            mean_edge_length: KeyScalar::new(sequence, |k| mean(k.edge_lengths())),
        })
    }

    fn faces_of(&self, v: usize) -> &[u32] {
        let range = self.vertex_face_offsets[v] as usize..self.vertex_face_offsets[v + 1] as usize;
        &self.vertex_faces[range]
    }

    /// Normals at t, the EDI offsets μ(t) (the planes' distances from the
    /// lerped centre c(t)) and every vertex's inverse normal matrix.
    fn planes(&self, t: f64, s: &mut Scratch) {
        self.normals
            .face_normals(t, &mut s.normals_scratch, &mut s.normals);
        s.centre = self.keys.centroid.at(t);
        self.distance.evaluate(t, &mut s.offsets);
        for (v, inverse) in s.inverse.iter_mut().enumerate() {
            let mut m = [0.0; 6];
            for &f in self.faces_of(v) {
                let n = s.normals[f as usize];
                m = add6(m, outer(n));
            }
            *inverse = symmetric_inverse(m);
        }
    }

    /// Every vertex from the planes at distances `offsets` from `centre`
    /// (least squares over its faces). Solving for the vertex relative to
    /// the centre keeps the regularisation, and the rounding, independent of
    /// where the shape is.
    fn vertices(
        &self,
        normals: &[Vec3],
        inverse: &[[f64; 6]],
        offsets: &[f64],
        centre: Vec3,
        out: &mut [Vec3],
    ) {
        for (v, x) in out.iter_mut().enumerate() {
            let mut b = [0.0; 3];
            for &f in self.faces_of(v) {
                b = add(b, scale(normals[f as usize], offsets[f as usize]));
            }
            let y = symmetric_apply(&inverse[v], b);
            // One step of iterative refinement on the planes' own residuals takes out
            // the Tikhonov term's bias (relative 1e-14 / the fit's smallest eigenvalue,
            // 1e-9 of the diagonal on smooth meshes), so that A → A gives A; where the
            // fit is degenerate the step stays as bounded as the first.
            let mut residual = [0.0; 3];
            for &f in self.faces_of(v) {
                let n = normals[f as usize];
                residual = add(residual, scale(n, offsets[f as usize] - dot(n, y)));
            }
            *x = add(centre, add(y, symmetric_apply(&inverse[v], residual)));
        }
    }

    /// Gauss–Newton on the offsets towards the lerped areas; leaves the
    /// largest relative residual in the scratch.
    fn fit_areas(&self, t: f64, s: &mut Scratch, out: &mut [Vec3]) {
        let (Some(solve), Some(a)) = (&self.areas, &mut s.area) else {
            return;
        };
        let c = &*self.connectivity;
        self.area.evaluate(t, &mut a.target);
        a.correction = close_areas(&s.normals, &mut a.target);
        let measure = |x: &[Vec3], normals: &[Vec3], target: &[f64], residual: &mut [f64]| {
            let mut energy = 0.0;
            let mut worst: f64 = 0.0;
            for (f, r) in residual.iter_mut().enumerate() {
                let relative = (projected_area(c, x, normals[f], f) - target[f]) / target[f];
                *r = relative;
                energy += relative * relative;
                worst = worst.max(relative.abs());
            }
            (energy, worst)
        };
        let (mut energy, mut worst) = measure(out, &s.normals, &a.target, &mut a.residual);
        // Where vertices lie on more than three faces, no polyhedron with these
        // planes exists and the areas can be met only in least squares: the
        // fit has converged when it settles (reported with its residual).
        a.settled = false;
        for _ in 0..AREA_ITERATIONS {
            if worst <= AREA_TOLERANCE {
                a.settled = true;
                break;
            }
            solve.jacobian_values(c, self, s.normals.as_slice(), &s.inverse, out, a);
            let Some(()) = solve.step(a) else {
                break;
            };
            // Offsets minus the step, halved until the residual drops.
            let mut step = 1.0;
            let mut accepted = false;
            for _ in 0..8 {
                for (f, d) in a.trial_offsets.iter_mut().enumerate() {
                    *d = s.offsets[f] - step * a.rhs[(f, 0)];
                }
                self.vertices(
                    &s.normals,
                    &s.inverse,
                    &a.trial_offsets,
                    s.centre,
                    &mut a.trial,
                );
                let (e, w) = measure(&a.trial, &s.normals, &a.target, &mut a.residual);
                if e < energy {
                    a.settled = energy - e <= SETTLED * energy;
                    (energy, worst, accepted) = (e, w, true);
                    break;
                }
                step *= 0.5;
            }
            if !accepted {
                // No descent along the Gauss–Newton step: a least-squares
                // minimum to rounding. The residuals are the accepted iterate's.
                measure(out, &s.normals, &a.target, &mut a.residual);
                a.settled = true;
                break;
            }
            s.offsets.copy_from_slice(&a.trial_offsets);
            out.copy_from_slice(&a.trial);
            if a.settled {
                break;
            }
        }
        a.worst = worst;
    }

    fn run(&self, t: f64, s: &mut Scratch, out: &mut [Vec3]) {
        self.planes(t, s);
        self.vertices(&s.normals, &s.inverse, &s.offsets, s.centre, out);
        if self.scalar == FaceScalar::Area {
            self.fit_areas(t, s, out);
        }
    }
}

impl AreaSolve {
    fn new(c: &Connectivity, vertex_face_offsets: &[u32], vertex_faces: &[u32]) -> AreaSolve {
        let faces_of = |v: usize| {
            &vertex_faces[vertex_face_offsets[v] as usize..vertex_face_offsets[v + 1] as usize]
        };
        // Jᵀ by columns f: the sorted faces touching f's vertices.
        let mut col_ptr = vec![0usize];
        let mut row_idx = Vec::new();
        let mut corner_entries = Vec::new();
        let mut corner_offsets = vec![0u32];
        let mut touching = Vec::new();
        for f in 0..c.face_count() {
            touching.clear();
            for &v in c.face_vertices(FaceId::new(f)) {
                touching.extend_from_slice(faces_of(v as usize));
            }
            touching.sort_unstable();
            touching.dedup();
            let start = row_idx.len();
            row_idx.extend(touching.iter().map(|&g| g as usize));
            for &v in c.face_vertices(FaceId::new(f)) {
                for g in faces_of(v as usize) {
                    let k = touching.binary_search(g).expect("a touching face");
                    corner_entries.push((start + k) as u32);
                }
                corner_offsets.push(corner_entries.len() as u32);
            }
            col_ptr.push(row_idx.len());
        }
        let n = c.face_count();
        let jacobian_t = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        // J: the transpose, with each entry's place.
        let mut counts = vec![0usize; n + 1];
        for &g in jacobian_t.row_idx() {
            counts[g + 1] += 1;
        }
        for g in 0..n {
            counts[g + 1] += counts[g];
        }
        let mut fill = counts.clone();
        let mut rows = vec![0usize; jacobian_t.row_idx().len()];
        let mut transpose_place = vec![0u32; rows.len()];
        for f in 0..n {
            let range = jacobian_t.col_ptr()[f]..jacobian_t.col_ptr()[f + 1];
            for k in range {
                let g = jacobian_t.row_idx()[k];
                rows[fill[g]] = f;
                transpose_place[k] = fill[g] as u32;
                fill[g] += 1;
            }
        }
        let jacobian = SymbolicSparseColMat::new_checked(n, n, counts, None, rows);
        let (normal, product) =
            sparse_sparse_matmul_symbolic(jacobian_t.as_ref(), jacobian.as_ref())
                .expect("memory for JᵀJ's pattern");
        let diagonal = (0..n)
            .map(|f| {
                let start = normal.col_ptr()[f];
                let rows = &normal.row_idx()[start..normal.col_ptr()[f + 1]];
                (start + rows.binary_search(&f).expect("JᵀJ has its diagonal")) as u32
            })
            .collect();
        let cholesky = SparseCholesky::ordered(normal.as_ref());
        AreaSolve {
            jacobian_t,
            jacobian,
            transpose_place,
            corner_entries,
            corner_offsets,
            normal,
            product,
            diagonal,
            cholesky,
        }
    }

    fn scratch(&self, faces: usize, vertices: usize) -> AreaScratch {
        let stack = MemBuffer::new(self.cholesky.scratch().or(
            sparse_sparse_matmul_numeric_scratch::<usize, f64>(self.normal.as_ref(), Par::Seq),
        ));
        AreaScratch {
            target: vec![0.0; faces],
            residual: vec![0.0; faces],
            trial_offsets: vec![0.0; faces],
            trial: vec![[0.0; 3]; vertices],
            jacobian_t: vec![0.0; self.jacobian_t.row_idx().len()],
            jacobian: vec![0.0; self.jacobian.row_idx().len()],
            normal: vec![0.0; self.normal.row_idx().len()],
            factor: vec![0.0; self.cholesky.factor_len()],
            rhs: Mat::zeros(faces, 1),
            stack,
            worst: 0.0,
            correction: 0.0,
            settled: true,
        }
    }

    /// J at the vertices `x`: ∂(relative area of f)/∂(offset of g) =
    /// Σ over the corners v of f on g: ½ (N_f × (x_prev − x_next)) · M_v⁻¹ N_g,
    /// divided by the target area.
    fn jacobian_values(
        &self,
        c: &Connectivity,
        plan: &PlanePlan,
        normals: &[Vec3],
        inverse: &[[f64; 6]],
        x: &[Vec3],
        a: &mut AreaScratch,
    ) {
        a.jacobian_t.fill(0.0);
        let mut corner = 0;
        for f in 0..c.face_count() {
            let vertices = c.face_vertices(FaceId::new(f));
            let k = vertices.len();
            let n = normals[f];
            for (i, &v) in vertices.iter().enumerate() {
                let (prev, next) = (vertices[(i + k - 1) % k], vertices[(i + 1) % k]);
                let gradient = scale(
                    cross(n, sub(x[prev as usize], x[next as usize])),
                    0.5 / a.target[f],
                );
                // M_v⁻¹ is symmetric: gradient · M⁻¹ N_g = (M⁻¹ gradient) · N_g.
                let pulled = symmetric_apply(&inverse[v as usize], gradient);
                let entries = &self.corner_entries[self.corner_offsets[corner] as usize
                    ..self.corner_offsets[corner + 1] as usize];
                for (&g, &entry) in plan.faces_of(v as usize).iter().zip(entries) {
                    a.jacobian_t[entry as usize] += dot(pulled, normals[g as usize]);
                }
                corner += 1;
            }
        }
        for (k, &place) in self.transpose_place.iter().enumerate() {
            a.jacobian[place as usize] = a.jacobian_t[k];
        }
    }

    /// Solves (JᵀJ + λ D) δ = Jᵀ r into the scratch's right-hand side;
    /// `None` when the factorisation fails.
    fn step(&self, a: &mut AreaScratch) -> Option<()> {
        let jt = SparseColMatRef::new(self.jacobian_t.as_ref(), &a.jacobian_t);
        let j = SparseColMatRef::new(self.jacobian.as_ref(), &a.jacobian);
        sparse_sparse_matmul_numeric(
            SparseColMatMut::new(self.normal.as_ref(), &mut a.normal),
            Accum::Replace,
            jt,
            j,
            1.0,
            &self.product,
            Par::Seq,
            MemStack::new(&mut a.stack),
        );
        let diagonal_mean = self
            .diagonal
            .iter()
            .map(|&k| a.normal[k as usize])
            .sum::<f64>()
            / self.diagonal.len().max(1) as f64;
        for &k in &self.diagonal {
            a.normal[k as usize] += AREA_DAMPING * diagonal_mean + f64::MIN_POSITIVE;
        }
        // Jᵀ r: column f of Jᵀ times r_f.
        for g in 0..a.rhs.nrows() {
            a.rhs[(g, 0)] = 0.0;
        }
        for f in 0..a.residual.len() {
            let range = self.jacobian_t.col_ptr()[f]..self.jacobian_t.col_ptr()[f + 1];
            for k in range {
                a.rhs[(self.jacobian_t.row_idx()[k], 0)] += a.jacobian_t[k] * a.residual[f];
            }
        }
        let matrix = SparseColMatRef::new(self.normal.as_ref(), &a.normal);
        if !self
            .cholesky
            .factorize(&mut a.factor, matrix, MemStack::new(&mut a.stack))
        {
            return None;
        }
        self.cholesky
            .solve_in_place(&a.factor, a.rhs.as_mut(), MemStack::new(&mut a.stack));
        Some(())
    }
}

/// Minkowski's condition: the faces of a closed polyhedron satisfy
/// Σ A_i N_i = 0, and lerped areas on interpolated normals do not, so no
/// polyhedron has them all. They are closed first by the smallest relative
/// change, `A_i ← A_i − A_i² N_i · λ` with `(Σ A_i² N_i N_iᵀ) λ = Σ A_i N_i`
/// (for convex faces Minkowski's theorem then gives one polyhedron); returns
/// the largest relative change.
fn close_areas(normals: &[Vec3], areas: &mut [f64]) -> f64 {
    // The inverse goes through a determinant, the sixth power of the areas
    // (the twelfth of the coordinates): on areas scaled by a power of two
    // near 1 / the largest, exactly, it stays in range; the changes do not
    // depend on the areas' unit.
    let largest_area = areas.iter().fold(0.0f64, |m, a| m.max(a.abs()));
    let unit = if largest_area > 0.0 && largest_area.is_finite() {
        (-largest_area.log2().floor()).exp2()
    } else {
        1.0
    };
    let mut m = [0.0; 6];
    let mut sum = [0.0; 3];
    for (n, &area) in normals.iter().zip(areas.iter()) {
        m = add6(m, outer(scale(*n, area * unit)));
        sum = add(sum, scale(*n, area * unit));
    }
    let lambda = symmetric_apply(&symmetric_inverse(m), sum);
    let mut largest: f64 = 0.0;
    for (n, area) in normals.iter().zip(areas.iter_mut()) {
        let change = *area * unit * dot(*n, lambda);
        largest = largest.max(change.abs());
        *area -= *area * change;
    }
    largest
}

/// Every vertex's faces, as CSR (offsets per vertex, face ids).
fn vertex_face_lists(c: &Connectivity) -> (Vec<u32>, Vec<u32>) {
    let mut offsets = vec![0u32];
    let mut faces = Vec::with_capacity(c.halfedge_count());
    for v in 0..c.vertex_count() {
        faces.extend(c.outgoing(VertexId::new(v)).map(|h| c.face(h).0));
        offsets.push(faces.len() as u32);
    }
    (offsets, faces)
}

/// The vertex planes must fix every vertex: the normals of its faces span
/// space (the normalised determinant of Σ N Nᵀ is not ~0).
fn check_vertices_fixed(
    method: Method,
    side: &str,
    normals: &[Vec3],
    offsets: &[u32],
    faces: &[u32],
) -> Result<(), MeshError> {
    for v in 0..offsets.len() - 1 {
        let own = &faces[offsets[v] as usize..offsets[v + 1] as usize];
        let m = own
            .iter()
            .fold([0.0; 6], |m, &f| add6(m, outer(normals[f as usize])));
        let trace = m[0] + m[3] + m[5];
        if determinant(m) <= FACE_SPAN_TOLERANCE * (trace / 3.0).powi(3) {
            return Err(MeshError::MethodNotApplicable {
                method: method.name(),
                reason: format!(
                    "vertex {} of {side}: the planes of its {} faces do not fix it (they are parallel to one line, e.g. coplanar faces of a flat region); choose intrinsic or two-phase",
                    VertexId::new(v),
                    own.len()
                ),
            });
        }
    }
    Ok(())
}

/// EGI needs convex faces (Theorem 4.1): every corner turns the same way
/// about the face normal.
fn check_convex_faces(
    method: Method,
    side: &str,
    c: &Connectivity,
    positions: &[Vec3],
    normals: &[Vec3],
) -> Result<(), MeshError> {
    for (f, &normal) in normals.iter().enumerate() {
        let vertices = c.face_vertices(FaceId::new(f));
        let k = vertices.len();
        if k == 3 {
            continue;
        }
        for i in 0..k {
            let p = |j: usize| positions[vertices[(i + j) % k] as usize];
            let turn = dot(cross(sub(p(1), p(0)), sub(p(2), p(1))), normal);
            if turn < 0.0 {
                return Err(MeshError::MethodNotApplicable {
                    method: method.name(),
                    reason: format!(
                        "face {} of {side} is not convex (reflex corner at vertex {}): the connected EGI fixes only polyhedra with convex faces; choose fag-edi or intrinsic",
                        FaceId::new(f),
                        VertexId(vertices[(i + 1) % k])
                    ),
                });
            }
        }
    }
    Ok(())
}

/// `½ N · Σ x_k × x_{k+1}` over face `f`'s corners.
fn projected_area(c: &Connectivity, x: &[Vec3], normal: Vec3, f: usize) -> f64 {
    let vertices = c.face_vertices(FaceId::new(f));
    let mut sum = [0.0; 3];
    let origin = x[vertices[0] as usize];
    for w in 1..vertices.len() - 1 {
        let (p, q) = (x[vertices[w] as usize], x[vertices[w + 1] as usize]);
        sum = add(sum, cross(sub(p, origin), sub(q, origin)));
    }
    0.5 * dot(normal, sum)
}

/// Upper triangle of `n nᵀ`: (xx, xy, xz, yy, yz, zz).
#[inline]
fn outer(n: Vec3) -> [f64; 6] {
    [
        n[0] * n[0],
        n[0] * n[1],
        n[0] * n[2],
        n[1] * n[1],
        n[1] * n[2],
        n[2] * n[2],
    ]
}

#[inline]
fn add6(a: [f64; 6], b: [f64; 6]) -> [f64; 6] {
    std::array::from_fn(|k| a[k] + b[k])
}

#[inline]
fn determinant(m: [f64; 6]) -> f64 {
    let [xx, xy, xz, yy, yz, zz] = m;
    xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz)
}

/// The inverse of a symmetric 3 × 3 matrix (upper triangle), regularised by
/// a tiny multiple of its trace.
#[inline]
fn symmetric_inverse(m: [f64; 6]) -> [f64; 6] {
    let shift = FIT_REGULARISATION * (m[0] + m[3] + m[5]);
    let [xx, xy, xz, yy, yz, zz] = m;
    let (xx, yy, zz) = (xx + shift, yy + shift, zz + shift);
    let cofactor = [
        yy * zz - yz * yz,
        xz * yz - xy * zz,
        xy * yz - xz * yy,
        xx * zz - xz * xz,
        xy * xz - xx * yz,
        xx * yy - xy * xy,
    ];
    let det = xx * cofactor[0] + xy * cofactor[1] + xz * cofactor[2];
    let inverse = if det != 0.0 { 1.0 / det } else { 0.0 };
    cofactor.map(|x| x * inverse)
}

#[inline]
fn symmetric_apply(m: &[f64; 6], v: Vec3) -> Vec3 {
    [
        m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
        m[1] * v[0] + m[3] * v[1] + m[4] * v[2],
        m[2] * v[0] + m[4] * v[1] + m[5] * v[2],
    ]
}

impl Plan for PlanePlan {
    type Scratch = Scratch;

    fn method(&self) -> Method {
        match self.scalar {
            FaceScalar::Distance => Method::FagEdi,
            FaceScalar::Area => Method::FagEgi,
        }
    }

    fn connectivity(&self) -> &Arc<Connectivity> {
        &self.connectivity
    }

    fn scratch(&self) -> Scratch {
        let c = &*self.connectivity;
        Scratch {
            normals_scratch: self.normals.scratch(),
            normals: vec![[0.0; 3]; c.face_count()],
            offsets: vec![0.0; c.face_count()],
            centre: [0.0; 3],
            inverse: vec![[0.0; 6]; c.vertex_count()],
            area: self
                .areas
                .as_ref()
                .map(|a| a.scratch(c.face_count(), c.vertex_count())),
        }
    }

    fn evaluate(&self, t: f64, s: &mut Scratch, out: &mut [Vec3]) {
        self.run(t, s, out);
    }

    fn placement(&self) -> Option<&KeyPlacement> {
        Some(&self.keys)
    }

    /// The vertex defects (distance of each vertex from the planes of its
    /// faces, root mean square over them, over the lerped mean edge length)
    /// and, for `fag-egi`, the relative area residuals.
    fn defects(&self, t: f64) -> Option<Defects> {
        let c = &*self.connectivity;
        let s = &mut self.scratch();
        let mut x = vec![[0.0; 3]; c.vertex_count()];
        if self.keys.is_key(t) {
            // The inputs themselves: their own planes pass through them.
            return Some(Defects {
                vertex_mean: 0.0,
                vertex_max: 0.0,
                area_mean: (self.scalar == FaceScalar::Area).then_some(0.0),
                area_max: (self.scalar == FaceScalar::Area).then_some(0.0),
                area_correction: (self.scalar == FaceScalar::Area).then_some(0.0),
                converged: true,
            });
        }
        self.run(t, s, &mut x);
        let length = self.mean_edge_length.at(t);
        let (mut sum, mut max) = (0.0, 0.0f64);
        for (v, p) in x.iter().enumerate() {
            let faces = self.faces_of(v);
            let squares: f64 = faces
                .iter()
                .map(|&f| {
                    let f = f as usize;
                    (dot(s.normals[f], sub(*p, s.centre)) - s.offsets[f]).powi(2)
                })
                .sum();
            let defect = (squares / faces.len() as f64).sqrt() / length;
            sum += defect;
            max = max.max(defect);
        }
        let vertex_mean = sum / x.len().max(1) as f64;
        let mut correction = None;
        let (area_mean, area_max, converged) = match &s.area {
            Some(a) => {
                let mean = a.residual.iter().map(|r| r.abs()).sum::<f64>()
                    / a.residual.len().max(1) as f64;
                correction = Some(a.correction);
                (
                    Some(mean),
                    Some(a.worst),
                    (a.settled && a.worst <= AREA_SETTLED) || a.worst <= AREA_CONVERGED,
                )
            }
            None => (None, None, true),
        };
        Some(Defects {
            vertex_mean,
            vertex_max: max,
            area_mean,
            area_max,
            area_correction: correction,
            converged,
        })
    }
}

#[cfg(test)]
mod tests;
