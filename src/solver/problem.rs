//! The quasistatic problem of one soft body: the total energy
//! $$E(x) = \sum_e V_e \det(F_{p,e})\,\psi_e\!\left(F_e(x) F_{p,e}^{-1}\right)
//!        + \sum_s \frac{k_s}{2}\|p_s(x) - t_s\|^2 - \sum_i m_i\, g \cdot x_i,$$
//! its gradient, and its projected Hessian assembled in parallel into a
//! [`HessianPattern`].
//!
//! Parallel assembly: the tets are cut into one contiguous range per thread;
//! each range is assembled into its own value and gradient buffer (no
//! synchronization), and the buffers are summed in a fixed order, so the
//! result is deterministic for a given thread count.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::frozen::FrozenVertices;
use super::pattern::{HessianPattern, TET_PAIRS, attachment_pair};
use crate::fem::element::{Mat12, TetElement};
use crate::fem::mesh::signed_volume;
use crate::fem::spd::SpdError;
use crate::fem::{AttachmentSet, Material, PlasticStrain, Tet4Mesh};

/// Why a problem cannot be set up as asked.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ProblemError {
    /// A per-tet array has the wrong length.
    #[error("expected {expected} {what} (one per tet), got {got}")]
    Count {
        /// What was given.
        what: &'static str,
        /// One per tet.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A plastic strain is not SPD.
    #[error("plastic strain of tet {tet}: {source}")]
    Strain {
        /// The tet.
        tet: usize,
        /// What is wrong.
        #[source]
        source: SpdError,
    },
    /// The mesh is invalid.
    #[error("mesh: {0}")]
    Mesh(#[from] crate::fem::MeshError),
    /// An attachment is invalid.
    #[error("attachment: {0}")]
    Attachment(#[from] crate::fem::attachment::AttachmentError),
    /// A tet refers to a material that does not exist.
    #[error("tet {tet} uses material {material}, but there are {count}")]
    MaterialIndex {
        /// The tet.
        tet: usize,
        /// Its material index.
        material: usize,
        /// Number of materials.
        count: usize,
    },
}

/// A soft body: rest mesh, materials, plastic strains, attachments, gravity.
#[derive(Clone, Debug)]
pub struct QuasistaticProblem {
    /// Rest mesh.
    pub mesh: Tet4Mesh,
    materials: Vec<Material>,
    /// (n_tets) index into `materials`.
    tet_material: Vec<u16>,
    /// (n_tets) plastic strains, symmetric 3×3 as six numbers.
    strains: Vec<PlasticStrain>,
    /// (n_tets) $B = D_m^{-1}F_p^{-1}$ and $W = V\det F_p$, derived from `strains`.
    elements: Vec<TetElement>,
    /// Springs to targets; targets may be moved between solves.
    pub attachments: AttachmentSet,
    /// Gravitational acceleration, m/s² (`None`: off, the default).
    pub gravity: Option<Vector3<f64>>,
    /// (n_vertices) lumped masses, kg.
    masses: Vec<f64>,
    /// Characteristic force $\overline{\mu_e V_e^{2/3}}$, N: the gradient norm is measured against it.
    force_scale: f64,
    /// Vertices held where they are ([`super::frozen`]); `None`: all free.
    frozen: Option<FrozenVertices>,
}

impl QuasistaticProblem {
    /// A body of one material, without plastic strain.
    pub fn new(mesh: Tet4Mesh, material: Material) -> Self {
        let n = mesh.n_tets();
        Self::with_materials(mesh, vec![material], vec![0; n]).expect("one material for all tets is always valid")
    }

    /// A body with a material per tet (`tet_material[e]` indexes `materials`).
    pub fn with_materials(
        mesh: Tet4Mesh,
        materials: Vec<Material>,
        tet_material: Vec<u16>,
    ) -> Result<Self, ProblemError> {
        if tet_material.len() != mesh.n_tets() {
            return Err(ProblemError::Count {
                what: "material indices",
                expected: mesh.n_tets(),
                got: tet_material.len(),
            });
        }
        if let Some((tet, &m)) = tet_material
            .iter()
            .enumerate()
            .find(|&(_, &m)| m as usize >= materials.len())
        {
            return Err(ProblemError::MaterialIndex {
                tet,
                material: m as usize,
                count: materials.len(),
            });
        }
        let mut masses = vec![0.0; mesh.n_vertices()];
        let mut scale = 0.0;
        for (e, t) in mesh.tets.iter().enumerate() {
            let mat = &materials[tet_material[e] as usize];
            for &v in t {
                masses[v as usize] += 0.25 * mat.density * mesh.volumes[e];
            }
            scale += mat.lame.mu * mesh.volumes[e].powf(2.0 / 3.0);
        }
        let force_scale = (scale / mesh.n_tets() as f64).max(f64::MIN_POSITIVE);
        let elements = (0..mesh.n_tets())
            .map(|e| TetElement::new(&mesh.dm_inv[e], mesh.volumes[e], &PlasticStrain::IDENTITY))
            .collect();
        Ok(Self {
            strains: vec![PlasticStrain::IDENTITY; mesh.n_tets()],
            mesh,
            materials,
            tet_material,
            elements,
            attachments: AttachmentSet::default(),
            gravity: None,
            masses,
            force_scale,
            frozen: None,
        })
    }

    /// Freezes the vertices flagged in `mask` (one flag per vertex) where they
    /// are in the positions each solve starts from ([`super::frozen`]), or
    /// frees them all (`None`). A solver built before the change refuses
    /// this problem: build a new one ([`super::NewtonSolver::new`]).
    pub fn set_frozen(&mut self, mask: Option<Vec<bool>>) -> Result<(), ProblemError> {
        self.frozen = match mask {
            None => None,
            Some(m) if m.len() != self.mesh.n_vertices() => {
                return Err(ProblemError::Count {
                    what: "frozen flags (one per vertex)",
                    expected: self.mesh.n_vertices(),
                    got: m.len(),
                });
            }
            Some(m) => Some(FrozenVertices::new(m, &self.mesh.tets)),
        };
        Ok(())
    }

    /// The frozen vertices, if any.
    pub fn frozen(&self) -> Option<&FrozenVertices> {
        self.frozen.as_ref()
    }

    /// Number of tets evaluated by the energy and the assembly.
    fn n_active(&self) -> usize {
        self.frozen
            .as_ref()
            .map_or(self.mesh.n_tets(), |f| f.active_tets().len())
    }

    /// The `i`-th evaluated tet.
    #[inline]
    fn active(&self, i: usize) -> usize {
        self.frozen.as_ref().map_or(i, |f| f.active_tets()[i] as usize)
    }

    /// Zeroes the gradient of the frozen vertices.
    fn zero_frozen(&self, grad: &mut [Vector3<f64>]) {
        if let Some(f) = &self.frozen {
            for (g, _) in grad.iter_mut().zip(f.mask()).filter(|(_, m)| **m) {
                *g = Vector3::zeros();
            }
        }
    }

    /// Sets every tet's plastic strain; each must be SPD.
    pub fn set_strains(&mut self, strains: &[PlasticStrain]) -> Result<(), ProblemError> {
        if strains.len() != self.mesh.n_tets() {
            return Err(ProblemError::Count {
                what: "plastic strains",
                expected: self.mesh.n_tets(),
                got: strains.len(),
            });
        }
        for (tet, s) in strains.iter().enumerate() {
            s.validate().map_err(|source| ProblemError::Strain { tet, source })?;
        }
        self.strains.copy_from_slice(strains);
        let mesh = &self.mesh;
        self.elements
            .par_iter_mut()
            .zip(strains.par_iter())
            .enumerate()
            .for_each(|(e, (el, s))| {
                *el = TetElement::new(&mesh.dm_inv[e], mesh.volumes[e], s);
            });
        Ok(())
    }

    /// (n_tets) current plastic strains.
    pub fn strains(&self) -> &[PlasticStrain] {
        &self.strains
    }

    /// Material of tet `e`.
    #[inline]
    pub fn material(&self, e: usize) -> &Material {
        &self.materials[self.tet_material[e] as usize]
    }

    /// (n_vertices) lumped masses, kg.
    pub fn masses(&self) -> &[f64] {
        &self.masses
    }

    /// Characteristic force (N) against which gradient norms are measured.
    pub fn force_scale(&self) -> f64 {
        self.force_scale
    }

    /// Per-tet element data.
    pub fn elements(&self) -> &[TetElement] {
        &self.elements
    }

    /// Total energy, J.
    pub fn energy(&self, x: &[Vector3<f64>]) -> f64 {
        let n = self.n_active();
        let elastic: f64 = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                (c * CHUNK..((c + 1) * CHUNK).min(n))
                    .map(|i| {
                        let e = self.active(i);
                        self.elements[e].energy(self.material(e), x, &self.mesh.tets[e])
                    })
                    .sum::<f64>()
            })
            .collect::<Vec<f64>>()
            .iter()
            .sum();
        elastic + self.attachments.energy(x) + self.gravity_energy(x)
    }

    fn gravity_energy(&self, x: &[Vector3<f64>]) -> f64 {
        match self.gravity {
            Some(g) => -x.iter().zip(&self.masses).map(|(xi, m)| m * g.dot(xi)).sum::<f64>(),
            None => 0.0,
        }
    }

    /// Total energy and its gradient (per vertex), serial.
    pub fn energy_gradient(&self, x: &[Vector3<f64>], grad: &mut [Vector3<f64>]) -> f64 {
        grad.iter_mut().for_each(|g| *g = Vector3::zeros());
        let mut energy = 0.0;
        for i in 0..self.n_active() {
            let e = self.active(i);
            let t = &self.mesh.tets[e];
            let (en, g) = self.elements[e].energy_gradient(self.material(e), x, t);
            energy += en;
            for a in 0..4 {
                grad[t[a] as usize] += Vector3::new(g[3 * a], g[3 * a + 1], g[3 * a + 2]);
            }
        }
        let energy = energy + self.add_external(x, grad);
        self.zero_frozen(grad);
        energy
    }

    /// Adds attachment and gravity gradients; returns their energy.
    fn add_external(&self, x: &[Vector3<f64>], grad: &mut [Vector3<f64>]) -> f64 {
        self.attachments.add_gradient(x, grad);
        self.attachments.energy(x) + self.add_gravity(x, grad)
    }

    /// Adds gravity's gradient to `grad`; returns its energy.
    fn add_gravity(&self, x: &[Vector3<f64>], grad: &mut [Vector3<f64>]) -> f64 {
        if let Some(g) = self.gravity {
            for (gi, m) in grad.iter_mut().zip(&self.masses) {
                *gi -= g * *m;
            }
        }
        self.gravity_energy(x)
    }

    /// Number of tets with $\det F \le 0$ in configuration `x`.
    pub fn count_inverted(&self, x: &[Vector3<f64>]) -> usize {
        self.mesh.tets.par_iter().filter(|t| signed_volume(x, t) <= 0.0).count()
    }

    /// Energy, gradient and (projected when `project`) Hessian, assembled in
    /// parallel into `buffers` (values in `pattern` order).
    pub fn assemble(
        &self,
        x: &[Vector3<f64>],
        pattern: &HessianPattern,
        project: bool,
        buffers: &mut AssemblyBuffers,
    ) -> f64 {
        let frozen = self.frozen.as_ref();
        let (n_tets, n_chunks, chunk) = self.assembly_chunks();
        let atts = &self.attachments.attachments;
        let att_chunk = atts.len().div_ceil(n_chunks);
        buffers.resize(n_chunks, pattern.nnz(), self.mesh.n_vertices());
        let energies: Vec<f64> = buffers
            .parts
            .par_iter_mut()
            .enumerate()
            .map(|(c, part)| {
                part.values.fill(0.0);
                part.grad.fill(Vector3::zeros());
                let mut energy = 0.0;
                for i in c * chunk..((c + 1) * chunk).min(n_tets) {
                    let e = self.active(i);
                    let t = &self.mesh.tets[e];
                    let (en, g, h) = self.elements[e].energy_gradient_hessian(self.material(e), x, t, project);
                    energy += en;
                    for a in 0..4 {
                        part.grad[t[a] as usize] += Vector3::new(g[3 * a], g[3 * a + 1], g[3 * a + 2]);
                    }
                    scatter_tet(pattern, frozen, t, &pattern.tet_ranks[e], &h, &mut part.values);
                }
                // this part's share of the springs, into its own buffers too
                for s in (c * att_chunk).min(atts.len())..((c + 1) * att_chunk).min(atts.len()) {
                    let att = &atts[s];
                    if att.stiffness == 0.0 {
                        // switched off (a contact spring out of contact): nothing to add
                        continue;
                    }
                    energy += att.energy(x);
                    att.add_gradient(x, &mut part.grad);
                    scatter_attachment(pattern, frozen, att, &pattern.attachment_ranks[s], x, &mut part.values);
                }
                energy
            })
            .collect();
        // fixed-order reduction into part 0
        let (first, rest) = buffers.parts.split_at_mut(1);
        let out = &mut first[0];
        if !rest.is_empty() {
            out.values.par_chunks_mut(1 << 14).enumerate().for_each(|(i, dst)| {
                let (off, len) = (i << 14, dst.len());
                for part in rest.iter() {
                    for (d, s) in dst.iter_mut().zip(&part.values[off..off + len]) {
                        *d += s;
                    }
                }
            });
            for part in rest.iter() {
                for (d, s) in out.grad.iter_mut().zip(&part.grad) {
                    *d += s;
                }
            }
        }
        let mut energy: f64 = energies.iter().sum();
        energy += self.add_gravity(x, &mut out.grad);
        if let Some(f) = frozen {
            // a frozen vertex: zero gradient, identity diagonal block, no coupling
            for (v, _) in f.mask().iter().enumerate().filter(|(_, m)| **m) {
                out.grad[v] = Vector3::zeros();
                for i in 0..3 {
                    out.values[pattern.diagonal[pattern.dof(v, i)] as usize] = 1.0;
                }
            }
        }
        energy
    }
}

impl QuasistaticProblem {
    /// Active tets, the number of parallel assembly chunks (one per thread,
    /// at least 256 tets each) and the tets per chunk.
    fn assembly_chunks(&self) -> (usize, usize, usize) {
        let n_tets = self.n_active();
        let n_chunks = rayon::current_num_threads().clamp(1, n_tets.div_ceil(256).max(1));
        (n_tets, n_chunks, n_tets.div_ceil(n_chunks))
    }

    /// Energy and gradient only (no Hessian), in parallel into `buffers`'
    /// gradient, with the chunks and the fixed reduction order of
    /// [`QuasistaticProblem::assemble`] (deterministic). The Hessian values in
    /// `buffers` are left as they were. Cheaper than a full assembly (no
    /// stress derivative, no projection, no scatter of the 12×12 blocks): the
    /// Newton solver uses it after steps taken near the tolerance and
    /// assembles the Hessian only when a step needs a new factor.
    pub fn assemble_gradient(&self, x: &[Vector3<f64>], buffers: &mut AssemblyBuffers) -> f64 {
        let (n_tets, n_chunks, chunk) = self.assembly_chunks();
        let atts = &self.attachments.attachments;
        let att_chunk = atts.len().div_ceil(n_chunks);
        buffers.resize_gradient(n_chunks, self.mesh.n_vertices());
        let energies: Vec<f64> = buffers
            .parts
            .par_iter_mut()
            .enumerate()
            .map(|(c, part)| {
                part.grad.fill(Vector3::zeros());
                let mut energy = 0.0;
                for i in c * chunk..((c + 1) * chunk).min(n_tets) {
                    let e = self.active(i);
                    let t = &self.mesh.tets[e];
                    let (en, g) = self.elements[e].energy_gradient(self.material(e), x, t);
                    energy += en;
                    for a in 0..4 {
                        part.grad[t[a] as usize] += Vector3::new(g[3 * a], g[3 * a + 1], g[3 * a + 2]);
                    }
                }
                for att in &atts[(c * att_chunk).min(atts.len())..((c + 1) * att_chunk).min(atts.len())] {
                    if att.stiffness == 0.0 {
                        continue;
                    }
                    energy += att.energy(x);
                    att.add_gradient(x, &mut part.grad);
                }
                energy
            })
            .collect();
        let (first, rest) = buffers.parts.split_at_mut(1);
        let out = &mut first[0];
        for part in rest.iter() {
            for (d, s) in out.grad.iter_mut().zip(&part.grad) {
                *d += s;
            }
        }
        let energy = energies.iter().sum::<f64>() + self.add_gravity(x, &mut out.grad);
        self.zero_frozen(&mut out.grad);
        energy
    }
}

/// Tets per chunk of the deterministic parallel energy sum.
const CHUNK: usize = 4096;

/// Adds an attachment's Hessian into the upper-triangular values: block
/// $(a, b)$ is $k\,w_a w_b P$.
fn scatter_attachment(
    pattern: &HessianPattern,
    frozen: Option<&FrozenVertices>,
    att: &crate::fem::Attachment,
    ranks: &[u32; super::pattern::ATTACHMENT_PAIRS],
    x: &[Vector3<f64>],
    values: &mut [f64],
) {
    let len = att.len as usize;
    let p3 = att.projector(x);
    for a in 0..len {
        for b in a..len {
            let block = p3 * (att.stiffness * att.weights[a] * att.weights[b]);
            let (va, vb) = (att.vertices[a], att.vertices[b]);
            if frozen.is_some_and(|f| f.is_frozen(va) || f.is_frozen(vb)) {
                continue;
            }
            if va == vb {
                // diagonal block (twice when a != b names a repeated vertex)
                let w = if a == b { 1.0 } else { 2.0 };
                for k in 0..3 {
                    for i in 0..=k {
                        if let Some(pos) = pattern.entry(va, i, va, k, 0) {
                            values[pos] += w * block[(i, k)];
                        }
                    }
                }
            } else {
                let r = ranks[attachment_pair(a, b)];
                for i in 0..3 {
                    for k in 0..3 {
                        if let Some(pos) = pattern.entry(va, i, vb, k, r) {
                            values[pos] += block[(i, k)];
                        }
                    }
                }
            }
        }
    }
}

/// Adds a tet's 12×12 Hessian into the upper-triangular values: per vertex
/// pair, the three columns of the higher (permuted) vertex each get a
/// contiguous run of three rows.
#[inline]
fn scatter_tet(
    pattern: &HessianPattern,
    frozen: Option<&FrozenVertices>,
    t: &[u32; 4],
    ranks: &[u32; 6],
    h: &Mat12,
    values: &mut [f64],
) {
    let p = t.map(|v| pattern.vertex_perm[v as usize] as usize);
    let held = |a: usize| frozen.is_some_and(|f| f.is_frozen(t[a]));
    for (pair, &(a, b)) in TET_PAIRS.iter().enumerate() {
        if held(a) || held(b) {
            continue;
        }
        let (row, col) = if p[a] < p[b] { (a, b) } else { (b, a) };
        let offset = 3 * ranks[pair] as usize;
        for k in 0..3 {
            let base = pattern.col_ptr[3 * p[col] + k] as usize + offset;
            for i in 0..3 {
                values[base + i] += h[(3 * row + i, 3 * col + k)];
            }
        }
    }
    for a in (0..4).filter(|&a| !held(a)) {
        let offset = 3 * pattern.n_lower[t[a] as usize] as usize;
        for k in 0..3 {
            let base = pattern.col_ptr[3 * p[a] + k] as usize + offset;
            for i in 0..=k {
                values[base + i] += h[(3 * a + i, 3 * a + k)];
            }
        }
    }
}

/// One thread's share of an assembly.
#[derive(Clone, Debug, Default)]
pub struct AssemblyPart {
    /// Hessian values in pattern order.
    pub values: Vec<f64>,
    /// (n_vertices) gradient.
    pub grad: Vec<Vector3<f64>>,
}

/// Reused assembly buffers; after [`QuasistaticProblem::assemble`] the result is in part 0.
#[derive(Clone, Debug, Default)]
pub struct AssemblyBuffers {
    parts: Vec<AssemblyPart>,
}

impl AssemblyBuffers {
    fn resize_gradient(&mut self, n_parts: usize, n_vertices: usize) {
        self.parts.resize_with(n_parts, AssemblyPart::default);
        for p in &mut self.parts {
            p.grad.resize(n_vertices, Vector3::zeros());
        }
    }

    fn resize(&mut self, n_parts: usize, nnz: usize, n_vertices: usize) {
        self.parts.resize_with(n_parts, AssemblyPart::default);
        for p in &mut self.parts {
            p.values.resize(nnz, 0.0);
            p.grad.resize(n_vertices, Vector3::zeros());
        }
    }

    /// Assembled Hessian values (pattern order).
    pub fn values(&self) -> &[f64] {
        &self.parts[0].values
    }

    /// Assembled gradient (per vertex).
    pub fn gradient(&self) -> &[Vector3<f64>] {
        &self.parts[0].grad
    }
}
