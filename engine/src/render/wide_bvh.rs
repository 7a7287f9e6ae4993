//! A 4-wide BVH with the four children's boxes stored side by side, so one ray tests
//! all four with a handful of SIMD instructions (Dammertz et al. 2008, "Shallow
//! Bounding Volume Hierarchies for Fast SIMD Ray Tracing of Incoherent Rays"; Wald et
//! al. 2008, "Getting Rid of Packets"). This is how Embree's single-ray kernels work.
//!
//! obvhs stays the builder: its binary PLOC tree (with reinsertion and leaf collapse)
//! is collapsed here into 4-wide nodes by repeatedly opening the child with the largest
//! surface area. The traversal is ours, generic over what a leaf holds: the mesh BVH's
//! leaves are [`TrianglePacket`](super::triangle_packet::TrianglePacket)s, the top
//! level's leaves are instances.

use arrayvec::ArrayVec;
use glam::{BVec4A, Vec3A, Vec4};
use obvhs::bvh2::Bvh2;

/// A child reference: a node index, or (with [`LEAF`] set) a leaf's first item in
/// bits 0..28 and its item count minus one in bits 28..31.
type ChildRef = u32;

/// Marks a [`ChildRef`] as a leaf.
const LEAF: u32 = 1 << 31;
/// An unused child slot (its box is empty, so no ray reaches it).
const EMPTY: ChildRef = u32::MAX;
/// Largest item count of a leaf.
const MAX_LEAF_ITEMS: u32 = 8;
/// Largest first item of a leaf.
const MAX_LEAF_FIRST: u32 = (1 << 28) - 1;
/// Stack entries kept on the call stack (enough for 15 levels of 4-wide nodes, a tree
/// of ~4^15 leaves when balanced); deeper trees get a heap stack.
const INLINE_STACK: usize = 46;
/// Most rays one packet traversal carries (a 4x4 block of pixels), one bit each of a
/// `u32` mask.
pub const MAX_PACKET_RAYS: usize = 16;

/// Per child of a node, the rays of a packet that cross its box. Ray `r` adds `2^r` to
/// the lanes of the children it crosses: sums of distinct powers of two below `2^16`
/// are exact in `f32`, so the lanes end as the children's ray masks. A ray's crossing
/// mask stays in its SIMD register, where moving it to an integer register and
/// shifting one bit into each child's mask took a tenth of the sphere's frame.
#[derive(Clone, Copy, Default)]
struct RayMasks(Vec4);

impl RayMasks {
    /// Adds ray `ray` (below [`MAX_PACKET_RAYS`]) to the children `crossed` marks.
    #[inline(always)]
    fn add(&mut self, ray: u32, crossed: BVec4A) {
        let bit = f32::from_bits((127 + ray) << 23);
        self.0 += Vec4::select(crossed, Vec4::splat(bit), Vec4::ZERO);
    }

    /// The ray mask of each child.
    #[inline(always)]
    fn per_child(self) -> [u32; 4] {
        self.0.to_array().map(|lane| lane as u32)
    }
}

/// A traversal stack: an [`ArrayVec`] on the call stack for trees that fit it (its
/// storage is not zeroed per traversal, as an array's was, and pushes copy single
/// entries, where copying a slice of them called `memcpy`: the two took about 6% of a
/// sphere frame's samples), or a vector for deeper trees.
trait TraversalStack<T> {
    fn push(&mut self, item: T);
    fn pop(&mut self) -> Option<T>;
}

impl<T, const N: usize> TraversalStack<T> for ArrayVec<T, N> {
    #[inline(always)]
    fn push(&mut self, item: T) {
        ArrayVec::push(self, item);
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<T> {
        ArrayVec::pop(self)
    }
}

impl<T> TraversalStack<T> for Vec<T> {
    #[inline(always)]
    fn push(&mut self, item: T) {
        Vec::push(self, item);
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<T> {
        Vec::pop(self)
    }
}

/// A ray ready for box tests: its inverse direction and the near/far box plane of each
/// axis, chosen once by the sign of the direction.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TraceRay {
    pub origin: Vec3A,
    pub direction: Vec3A,
    /// Per axis, the inverse direction and `origin * inverse` in all four lanes: a box
    /// plane `p` is crossed at `p * inverse - origin_scaled`.
    inverse: [Vec4; 3],
    origin_scaled: [Vec4; 3],
    /// For each axis, the index of the near plane's row in [`WideNode::planes`].
    near: [usize; 3],
    pub t_min: f32,
    pub t_max: f32,
}

impl TraceRay {
    /// A ray along `origin + t * direction` for `t` in `[t_min, t_max]`. Components of
    /// the direction closer to zero than 1e-20 (including -0.0) are replaced by +1e-20:
    /// the inverse stays finite, so a box plane through the origin gives 0, never NaN.
    #[inline(always)]
    pub fn new(origin: Vec3A, direction: Vec3A, t_min: f32, t_max: f32) -> Self {
        const TINY: f32 = 1e-20;
        let safe = Vec3A::select(direction.abs().cmplt(Vec3A::splat(TINY)), Vec3A::splat(TINY), direction);
        let inverse_direction = Vec3A::ONE / safe;
        let near = [
            if inverse_direction.x < 0.0 { 3 } else { 0 },
            if inverse_direction.y < 0.0 { 4 } else { 1 },
            if inverse_direction.z < 0.0 { 5 } else { 2 },
        ];
        let scaled = origin * inverse_direction;
        Self {
            origin,
            direction,
            inverse: inverse_direction.to_array().map(Vec4::splat),
            origin_scaled: scaled.to_array().map(Vec4::splat),
            near,
            t_min,
            t_max,
        }
    }

    /// The same ray from `origin` (for an object that is moved but not turned or
    /// scaled): the direction, its inverse and the box planes it picks are kept, and
    /// the result is the one [`Self::new`] gives for `origin`.
    #[inline(always)]
    pub fn moved_to(&self, origin: Vec3A) -> Self {
        let inverse = Vec3A::new(self.inverse[0].x, self.inverse[1].x, self.inverse[2].x);
        Self {
            origin,
            origin_scaled: (origin * inverse).to_array().map(Vec4::splat),
            ..*self
        }
    }
}

/// Four children's boxes, one plane per row (min x, min y, min z, max x, max y, max z),
/// one child per lane, and the four child references.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct WideNode {
    planes: [Vec4; 6],
    children: [ChildRef; 4],
}

impl WideNode {
    const UNUSED: Self = Self {
        planes: [
            Vec4::INFINITY,
            Vec4::INFINITY,
            Vec4::INFINITY,
            Vec4::NEG_INFINITY,
            Vec4::NEG_INFINITY,
            Vec4::NEG_INFINITY,
        ],
        children: [EMPTY; 4],
    };

    /// Entry distances of the ray into the four boxes, and a bit mask (bit i: child i)
    /// of the boxes it crosses within `[ray.t_min, t_max]`.
    #[inline(always)]
    fn intersect(&self, ray: &TraceRay, t_max: f32) -> (Vec4, u32) {
        let (near, crossed) = self.crossings(ray, t_max);
        (near, crossed.bitmask())
    }

    /// [`Self::intersect`] with the boxes crossed as a lane mask.
    #[inline(always)]
    fn crossings(&self, ray: &TraceRay, t_max: f32) -> (Vec4, BVec4A) {
        let rows = oriented_rows(ray.near);
        crossings_by(|i| self.planes[rows[i]], ray, t_max)
    }

    /// The box planes as a ray whose near planes are rows `near` meets them (see
    /// [`oriented_rows`]).
    #[inline(always)]
    fn oriented_planes(&self, near: [usize; 3]) -> [Vec4; 6] {
        oriented_rows(near).map(|row| self.planes[row])
    }

    /// [`Self::crossings`], from the planes [`Self::oriented_planes`] made for the
    /// ray's near planes when a packet shares them.
    #[inline(always)]
    fn crossings_oriented(&self, oriented: &Option<[Vec4; 6]>, ray: &TraceRay, t_max: f32) -> (Vec4, BVec4A) {
        match oriented {
            Some(planes) => crossings_by(|i| planes[i], ray, t_max),
            None => self.crossings(ray, t_max),
        }
    }

    /// The children some ray crosses (`crossing`, the rays per child), each with the
    /// rays crossing it and the nearest of their entries (`nearest`), sorted farthest
    /// first into `sorted`; returns how many there are.
    #[inline(always)]
    fn crossed_farthest_first(
        &self,
        crossing: [u32; 4],
        nearest: Vec4,
        sorted: &mut [(ChildRef, u32, f32); 4],
    ) -> usize {
        let nearest = nearest.to_array();
        let mut count = 0;
        for slot in 0..4 {
            if crossing[slot] != 0 {
                let entry = (self.children[slot], crossing[slot], nearest[slot]);
                insert_farthest_first(sorted, &mut count, entry, |e| e.2);
            }
        }
        count
    }
}

/// The rows of [`WideNode::planes`] in the order a ray whose near planes are rows
/// `near` meets them: near x, y, z, then far x, y, z (axis a's planes are rows a and
/// a + 3: the far one is the other).
#[inline(always)]
fn oriented_rows([nx, ny, nz]: [usize; 3]) -> [usize; 6] {
    [nx, ny, nz, 3 - nx, 5 - ny, 7 - nz]
}

/// Entry distances of `ray` into four boxes whose planes `plane(i)` gives in the
/// order of [`oriented_rows`], and the lanes of the boxes it crosses within
/// `[ray.t_min, t_max]`.
#[inline(always)]
fn crossings_by(plane: impl Fn(usize) -> Vec4, ray: &TraceRay, t_max: f32) -> (Vec4, BVec4A) {
    let slab = |row: usize, axis: usize| plane(row) * ray.inverse[axis] - ray.origin_scaled[axis];
    let near = slab(0, 0).max(slab(1, 1)).max(slab(2, 2).max(Vec4::splat(ray.t_min)));
    let far = slab(3, 0).min(slab(4, 1)).min(slab(5, 2).min(Vec4::splat(t_max)));
    (near, near.cmple(far))
}

/// The near planes all rays of `mask` share (their directions have one sign per axis,
/// as a block of camera rays mostly does and shadow rays toward a sun always do), or
/// `None`: a packet that shares them orders each node's planes once for all its rays.
#[inline(always)]
fn shared_near(rays: &[TraceRay], mask: u32) -> Option<[usize; 3]> {
    let first = rays.get(mask.trailing_zeros() as usize)?.near;
    let mut rest = mask;
    while rest != 0 {
        let ray = rest.trailing_zeros() as usize;
        rest &= rest - 1;
        if rays[ray].near != first {
            return None;
        }
    }
    Some(first)
}

/// A 4-wide BVH over items the caller stores (triangle packets, instances); leaves
/// hold ranges of those items.
#[derive(Clone, Debug)]
pub(crate) struct WideBvh {
    nodes: Vec<WideNode>,
    root: ChildRef,
    /// Stack entries a traversal may need (3 per level below the root, plus one).
    stack_needed: usize,
}

impl WideBvh {
    /// Collapses a binary BVH into 4-wide nodes. `make_leaf` receives each binary leaf's
    /// primitive indices (as obvhs stores them) and returns the range of items it
    /// stored for them, at most [`MAX_LEAF_ITEMS`] long.
    pub fn from_bvh2(bvh2: &Bvh2, mut make_leaf: impl FnMut(&[u32]) -> (u32, u32)) -> Self {
        let mut leaf_ref = |index: usize| -> ChildRef {
            let node = &bvh2.nodes[index];
            let first = node.first_index as usize;
            let primitives = &bvh2.primitive_indices[first..first + node.prim_count as usize];
            let (item, count) = make_leaf(primitives);
            assert!(
                (1..=MAX_LEAF_ITEMS).contains(&count) && item <= MAX_LEAF_FIRST,
                "a leaf holds 1..=8 items below 2^28 (got {count} at {item})"
            );
            LEAF | item | ((count - 1) << 28)
        };
        if bvh2.nodes.is_empty() {
            return Self {
                nodes: Vec::new(),
                root: EMPTY,
                stack_needed: 1,
            };
        }
        if bvh2.nodes[0].is_leaf() {
            return Self {
                nodes: Vec::new(),
                root: leaf_ref(0),
                stack_needed: 1,
            };
        }
        let mut nodes = vec![WideNode::UNUSED];
        let mut work = vec![(0usize, 0usize, 1usize)];
        let mut depth = 1;
        while let Some((binary, wide, level)) = work.pop() {
            depth = depth.max(level);
            for (slot, child) in open_children(bvh2, binary).into_iter().enumerate() {
                let Some(child) = child else { continue };
                let aabb = bvh2.nodes[child].aabb;
                let node = &mut nodes[wide];
                for axis in 0..3 {
                    node.planes[axis][slot] = aabb.min[axis];
                    node.planes[axis + 3][slot] = aabb.max[axis];
                }
                let reference = if bvh2.nodes[child].is_leaf() {
                    leaf_ref(child)
                } else {
                    nodes.push(WideNode::UNUSED);
                    work.push((child, nodes.len() - 1, level + 1));
                    (nodes.len() - 1) as ChildRef
                };
                nodes[wide].children[slot] = reference;
            }
        }
        Self {
            nodes,
            root: 0,
            stack_needed: 3 * depth + 1,
        }
    }

    /// Visits, nearest box first, every leaf the ray may hit closer than `*t_max`.
    /// `leaf(first, count, t_max)` tests the leaf's items and lowers `*t_max` to the
    /// closest hit it finds; boxes beyond it are skipped from then on.
    #[inline(always)]
    pub fn closest_hit(&self, ray: &TraceRay, t_max: &mut f32, mut leaf: impl FnMut(u32, u32, &mut f32)) {
        if self.stack_needed <= INLINE_STACK {
            let mut stack = ArrayVec::<_, INLINE_STACK>::new();
            self.closest_hit_with(&mut stack, ray, t_max, &mut leaf);
        } else {
            let mut stack = Vec::with_capacity(self.stack_needed);
            self.closest_hit_with(&mut stack, ray, t_max, &mut leaf);
        }
    }

    #[inline(always)]
    fn closest_hit_with(
        &self,
        stack: &mut impl TraversalStack<(ChildRef, f32)>,
        ray: &TraceRay,
        t_max: &mut f32,
        leaf: &mut impl FnMut(u32, u32, &mut f32),
    ) {
        if self.root == EMPTY {
            return;
        }
        let mut current = self.root;
        loop {
            // Descend toward the nearest child, leaving the others on the stack.
            while current & LEAF == 0 {
                let node = &self.nodes[current as usize];
                let (near, mut mask) = node.intersect(ray, *t_max);
                if mask == 0 {
                    current = EMPTY;
                    break;
                }
                let near = near.to_array();
                let mut hits = [(0u32, 0f32); 4];
                let mut count = 0;
                while mask != 0 {
                    let slot = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    insert_farthest_first(&mut hits, &mut count, (node.children[slot], near[slot]), |e| e.1);
                }
                for &entry in &hits[..count - 1] {
                    stack.push(entry);
                }
                current = hits[count - 1].0;
            }
            if current != EMPTY {
                leaf(current & MAX_LEAF_FIRST, ((current >> 28) & 7) + 1, t_max);
            }
            // The next box not yet beyond the closest hit.
            loop {
                let Some((reference, near)) = stack.pop() else {
                    return;
                };
                if near <= *t_max {
                    current = reference;
                    break;
                }
            }
        }
    }

    /// [`Self::closest_hit`] for several rays at once (at most [`MAX_PACKET_RAYS`]):
    /// the rays whose bits are set in `active` walk the tree together, each node is
    /// fetched once for all of them, and each ray tests its four boxes as it does
    /// alone. A child is visited with the mask of the rays that cross its box, nearest
    /// entry (over those rays) first. `leaf(first, count, mask, t_max)` tests the
    /// leaf's items against the rays in `mask` and lowers their entries of `t_max`.
    ///
    /// Camera rays through neighbouring pixels cross the same boxes: the per-ray tests
    /// of one node are independent, so they overlap in the pipeline where a lone ray
    /// waits for each node before it can fetch the next (Wald et al. 2001, "Interactive
    /// Rendering with Coherent Ray Tracing", with the wide nodes of Dammertz et al.).
    #[inline(always)]
    pub fn closest_hit_packet(
        &self,
        rays: &[TraceRay],
        active: u32,
        t_max: &mut [f32],
        mut leaf: impl FnMut(u32, u32, u32, &mut [f32]),
    ) {
        debug_assert!(rays.len() <= MAX_PACKET_RAYS && t_max.len() >= rays.len());
        debug_assert!(active.checked_shr(rays.len() as u32).unwrap_or(0) == 0);
        if self.stack_needed <= INLINE_STACK {
            let mut stack = ArrayVec::<_, INLINE_STACK>::new();
            self.closest_hit_packet_with(&mut stack, rays, active, t_max, &mut leaf);
        } else {
            let mut stack = Vec::with_capacity(self.stack_needed);
            self.closest_hit_packet_with(&mut stack, rays, active, t_max, &mut leaf);
        }
    }

    #[inline(always)]
    fn closest_hit_packet_with(
        &self,
        stack: &mut impl TraversalStack<(ChildRef, u32, f32)>,
        rays: &[TraceRay],
        active: u32,
        t_max: &mut [f32],
        leaf: &mut impl FnMut(u32, u32, u32, &mut [f32]),
    ) {
        if self.root == EMPTY || active == 0 {
            return;
        }
        let shared = shared_near(rays, active);
        let (mut current, mut mask) = (self.root, active);
        loop {
            while current & LEAF == 0 {
                let node = &self.nodes[current as usize];
                let oriented = shared.map(|near| node.oriented_planes(near));
                // Per child: the rays crossing its box and the nearest of their entries.
                let mut crossing = RayMasks::default();
                let mut nearest = Vec4::INFINITY;
                let mut rest = mask;
                while rest != 0 {
                    let ray = rest.trailing_zeros();
                    rest &= rest - 1;
                    let (near, crossed) = node.crossings_oriented(&oriented, &rays[ray as usize], t_max[ray as usize]);
                    nearest = nearest.min(Vec4::select(crossed, near, Vec4::INFINITY));
                    crossing.add(ray, crossed);
                }
                let mut hits = [(0, 0, 0.0); 4];
                let count = node.crossed_farthest_first(crossing.per_child(), nearest, &mut hits);
                if count == 0 {
                    current = EMPTY;
                    break;
                }
                for &entry in &hits[..count - 1] {
                    stack.push(entry);
                }
                (current, mask, _) = hits[count - 1];
            }
            if current != EMPTY {
                leaf(current & MAX_LEAF_FIRST, ((current >> 28) & 7) + 1, mask, t_max);
            }
            // The next box some ray may still reach before its closest hit: a ray whose
            // hit is nearer than every ray's entry into the box cannot.
            loop {
                let Some((reference, rays_crossing, near)) = stack.pop() else {
                    return;
                };
                let mut still = 0;
                let mut rest = rays_crossing;
                while rest != 0 {
                    let ray = rest.trailing_zeros();
                    rest &= rest - 1;
                    if near <= t_max[ray as usize] {
                        still |= 1 << ray;
                    }
                }
                if still != 0 {
                    (current, mask) = (reference, still);
                    break;
                }
            }
        }
    }

    /// True as soon as `leaf(first, count)` reports a hit for a leaf the ray reaches
    /// within `[ray.t_min, ray.t_max]`.
    #[inline(always)]
    pub fn any_hit(&self, ray: &TraceRay, mut leaf: impl FnMut(u32, u32) -> bool) -> bool {
        if self.stack_needed <= INLINE_STACK {
            let mut stack = ArrayVec::<_, INLINE_STACK>::new();
            self.any_hit_with(&mut stack, ray, &mut leaf)
        } else {
            let mut stack = Vec::with_capacity(self.stack_needed);
            self.any_hit_with(&mut stack, ray, &mut leaf)
        }
    }

    #[inline(always)]
    fn any_hit_with(
        &self,
        stack: &mut impl TraversalStack<ChildRef>,
        ray: &TraceRay,
        leaf: &mut impl FnMut(u32, u32) -> bool,
    ) -> bool {
        if self.root == EMPTY {
            return false;
        }
        stack.push(self.root);
        while let Some(current) = stack.pop() {
            if current & LEAF != 0 {
                if leaf(current & MAX_LEAF_FIRST, ((current >> 28) & 7) + 1) {
                    return true;
                }
                continue;
            }
            let node = &self.nodes[current as usize];
            let (_, mut mask) = node.intersect(ray, ray.t_max);
            while mask != 0 {
                let slot = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                stack.push(node.children[slot]);
            }
        }
        false
    }

    /// [`Self::any_hit`] for several rays at once (at most [`MAX_PACKET_RAYS`], those
    /// whose bits are set in `active`), as [`Self::closest_hit_packet`] walks them:
    /// `leaf(first, count, mask)` returns the rays of `mask` the leaf's items block.
    /// Returns the mask of the rays found blocked; each ray stops at its first block.
    #[inline(always)]
    pub fn any_hit_packet(&self, rays: &[TraceRay], active: u32, mut leaf: impl FnMut(u32, u32, u32) -> u32) -> u32 {
        self.any_hit_packet_in_order::<false>(rays, active, &mut leaf)
    }

    /// [`Self::any_hit_packet`] visiting the boxes the rays enter farthest first: for
    /// rays whose one hit lies in the last box they cross, as the exit of a ray inside a
    /// convex mesh does (the boxes around its origin, which it enters first, hold only
    /// the triangles it came in through).
    #[inline(always)]
    pub fn any_hit_packet_farthest_first(
        &self,
        rays: &[TraceRay],
        active: u32,
        mut leaf: impl FnMut(u32, u32, u32) -> u32,
    ) -> u32 {
        self.any_hit_packet_in_order::<true>(rays, active, &mut leaf)
    }

    #[inline(always)]
    fn any_hit_packet_in_order<const FARTHEST_FIRST: bool>(
        &self,
        rays: &[TraceRay],
        active: u32,
        leaf: &mut impl FnMut(u32, u32, u32) -> u32,
    ) -> u32 {
        debug_assert!(rays.len() <= MAX_PACKET_RAYS);
        if self.stack_needed <= INLINE_STACK {
            let mut stack = ArrayVec::<_, INLINE_STACK>::new();
            self.any_hit_packet_with::<FARTHEST_FIRST>(&mut stack, rays, active, leaf)
        } else {
            let mut stack = Vec::with_capacity(self.stack_needed);
            self.any_hit_packet_with::<FARTHEST_FIRST>(&mut stack, rays, active, leaf)
        }
    }

    #[inline(always)]
    fn any_hit_packet_with<const FARTHEST_FIRST: bool>(
        &self,
        stack: &mut impl TraversalStack<(ChildRef, u32)>,
        rays: &[TraceRay],
        active: u32,
        leaf: &mut impl FnMut(u32, u32, u32) -> u32,
    ) -> u32 {
        let mut blocked = 0;
        if self.root == EMPTY || active == 0 {
            return blocked;
        }
        let shared = shared_near(rays, active);
        stack.push((self.root, active));
        while let Some((current, rays_crossing)) = stack.pop() {
            let mask = rays_crossing & !blocked;
            if mask == 0 {
                continue;
            }
            if current & LEAF != 0 {
                blocked |= leaf(current & MAX_LEAF_FIRST, ((current >> 28) & 7) + 1, mask) & mask;
                if blocked == active {
                    return blocked;
                }
                continue;
            }
            let node = &self.nodes[current as usize];
            let oriented = shared.map(|near| node.oriented_planes(near));
            let mut crossing = RayMasks::default();
            let mut nearest = Vec4::INFINITY;
            let mut rest = mask;
            while rest != 0 {
                let ray = rest.trailing_zeros();
                rest &= rest - 1;
                let ray_data = &rays[ray as usize];
                let (near, crossed) = node.crossings_oriented(&oriented, ray_data, ray_data.t_max);
                if FARTHEST_FIRST {
                    nearest = nearest.min(Vec4::select(crossed, near, Vec4::INFINITY));
                }
                crossing.add(ray, crossed);
            }
            let crossing = crossing.per_child();
            if FARTHEST_FIRST {
                let mut sorted = [(0, 0, 0.0); 4];
                let count = node.crossed_farthest_first(crossing, nearest, &mut sorted);
                // Pushed nearest first, so the farthest is visited next.
                for &(child, rays_crossing, _) in sorted[..count].iter().rev() {
                    stack.push((child, rays_crossing));
                }
            } else {
                for (slot, &rays_crossing) in crossing.iter().enumerate() {
                    if rays_crossing != 0 {
                        stack.push((node.children[slot], rays_crossing));
                    }
                }
            }
        }
        blocked
    }

    /// Number of 4-wide nodes.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }
}

/// Inserts `entry` into the first `count` entries of `sorted`, which are ordered by
/// `distance`, farthest first (an insertion sort of a node's crossed children, so the
/// nearest is last and is visited next).
#[inline(always)]
fn insert_farthest_first<T: Copy>(sorted: &mut [T; 4], count: &mut usize, entry: T, distance: impl Fn(&T) -> f32) {
    let mut at = *count;
    while at > 0 && distance(&sorted[at - 1]) < distance(&entry) {
        sorted[at] = sorted[at - 1];
        at -= 1;
    }
    sorted[at] = entry;
    *count += 1;
}

/// Up to four binary nodes that replace `binary`'s two children: the inner child with
/// the largest surface area is opened into its two children until four are found or
/// only leaves are left.
fn open_children(bvh2: &Bvh2, binary: usize) -> [Option<usize>; 4] {
    let first = bvh2.nodes[binary].first_index as usize;
    let mut children = [Some(first), Some(first + 1), None, None];
    let mut count = 2;
    while count < 4 {
        let widest = (0..count)
            .filter(|&i| children[i].is_some_and(|c| !bvh2.nodes[c].is_leaf()))
            .max_by(|&a, &b| {
                let area = |i: usize| bvh2.nodes[children[i].unwrap_or(0)].aabb.half_area();
                area(a).total_cmp(&area(b))
            });
        let Some(widest) = widest else { break };
        let opened = bvh2.nodes[children[widest].unwrap_or(0)].first_index as usize;
        children[widest] = Some(opened);
        children[count] = Some(opened + 1);
        count += 1;
    }
    children
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use obvhs::BvhBuildParams;
    use obvhs::aabb::Aabb;
    use obvhs::bvh2::builder::build_bvh2;

    use super::*;

    #[test]
    fn a_moved_ray_is_the_ray_built_at_its_new_origin() {
        let bits = |ray: &TraceRay| {
            let lanes = |v: &[Vec4; 3]| v.map(|v| v.to_array().map(f32::to_bits));
            (
                ray.origin.to_array().map(f32::to_bits),
                ray.direction.to_array().map(f32::to_bits),
                lanes(&ray.inverse),
                lanes(&ray.origin_scaled),
                ray.near,
                ray.t_min.to_bits(),
                ray.t_max.to_bits(),
            )
        };
        let directions = [
            Vec3A::new(0.3, -0.8, 0.52),
            Vec3A::new(-0.0, 0.0, -1.0),
            Vec3A::new(1e-30, -2.5, 7.0),
        ];
        for direction in directions {
            let ray = TraceRay::new(Vec3A::new(0.7, 1.3, -2.1), direction, 0.0, 5.0);
            let origin = Vec3A::new(-3.25, 0.125, 9.5);
            assert_eq!(
                bits(&ray.moved_to(origin)),
                bits(&TraceRay::new(origin, direction, 0.0, 5.0))
            );
        }
    }

    /// Unit boxes on a 5x5x5 lattice, spaced 2 apart.
    fn lattice() -> Vec<Aabb> {
        let mut boxes = Vec::new();
        for i in 0..125 {
            let corner = Vec3A::new((i % 5) as f32, (i / 5 % 5) as f32, (i / 25) as f32) * 2.0;
            boxes.push(Aabb::new(corner, corner + Vec3A::ONE));
        }
        boxes
    }

    /// The lattice's boxes, the box index of each leaf item, and their 4-wide BVH.
    fn lattice_bvh() -> (Vec<Aabb>, Vec<u32>, WideBvh) {
        let boxes = lattice();
        let bvh2 = build_bvh2(&boxes, BvhBuildParams::medium_build(), &mut Duration::default());
        let mut items = Vec::new();
        let bvh = WideBvh::from_bvh2(&bvh2, |primitives| {
            let first = items.len() as u32;
            items.extend_from_slice(primitives);
            (first, primitives.len() as u32)
        });
        (boxes, items, bvh)
    }

    fn ray_box(ray: &TraceRay, aabb: &Aabb) -> Option<f32> {
        let t0 = (aabb.min - ray.origin) / ray.direction;
        let t1 = (aabb.max - ray.origin) / ray.direction;
        let near = t0.min(t1).max_element().max(ray.t_min);
        let far = t0.max(t1).min_element().min(ray.t_max);
        (near <= far).then_some(near)
    }

    #[test]
    fn traversal_finds_the_same_boxes_as_brute_force() {
        let (boxes, items, bvh) = lattice_bvh();
        assert!(bvh.node_count() > 1);
        for i in 0..2000u32 {
            // Directions from a fixed low-discrepancy sequence, some with zero components.
            let f = |k: u32| ((i * k) % 997) as f32 / 498.5 - 1.0;
            let mut direction = Vec3A::new(f(7), f(13), f(29));
            if i % 10 == 0 {
                direction.x = -0.0;
            }
            let direction = direction.normalize_or(Vec3A::X);
            let origin = Vec3A::new(4.5, 4.5, 4.5) + Vec3A::new(f(3), f(5), f(11)) * 6.0;
            let ray = TraceRay::new(origin, direction, 0.0, f32::INFINITY);
            let expected = boxes
                .iter()
                .filter_map(|b| ray_box(&ray, b))
                .fold(f32::INFINITY, f32::min);
            let mut closest = f32::INFINITY;
            bvh.closest_hit(&ray, &mut closest, |first, count, t_max| {
                for &index in &items[first as usize..(first + count) as usize] {
                    if let Some(t) = ray_box(&ray, &boxes[index as usize]) {
                        *t_max = t_max.min(t);
                    }
                }
            });
            assert!(
                closest == expected || (closest - expected).abs() < 1e-4,
                "ray {i}: {closest} against {expected}"
            );
            let any = bvh.any_hit(&ray, |first, count| {
                items[first as usize..(first + count) as usize]
                    .iter()
                    .any(|&index| ray_box(&ray, &boxes[index as usize]).is_some())
            });
            assert_eq!(any, expected.is_finite(), "ray {i}");
        }
    }

    /// Packets of 1 to 16 rays, from one origin (as camera rays) or from scattered
    /// origins, find for every ray the box brute force finds, closest and any; rays
    /// left out of the active mask are not touched.
    #[test]
    fn packet_traversal_finds_the_same_boxes_as_brute_force() {
        let (boxes, items, bvh) = lattice_bvh();
        let mut checked = 0;
        for packet in 0..300u32 {
            let size = 1 + (packet % MAX_PACKET_RAYS as u32) as usize;
            let shared_origin = packet % 2 == 0;
            let rays: Vec<TraceRay> = (0..size as u32)
                .map(|r| {
                    let i = packet * 17 + r;
                    let f = |k: u32| ((i * k) % 997) as f32 / 498.5 - 1.0;
                    let origin = if shared_origin {
                        Vec3A::new(-3.0, 4.5 + f(3), 4.5)
                    } else {
                        Vec3A::new(4.5, 4.5, 4.5) + Vec3A::new(f(3), f(5), f(11)) * 6.0
                    };
                    let direction = if shared_origin {
                        Vec3A::new(1.0, 0.3 * f(7), 0.3 * f(13))
                    } else {
                        Vec3A::new(f(7), f(13), f(29))
                    };
                    TraceRay::new(origin, direction.normalize_or(Vec3A::X), 0.0, f32::INFINITY)
                })
                .collect();
            // Every third packet leaves its first ray out.
            let all = (1u32 << size) - 1;
            let active = if packet % 3 == 0 { all & !1 } else { all };
            let mut closest = vec![f32::INFINITY; size];
            bvh.closest_hit_packet(&rays, active, &mut closest, |first, count, mask, t_max| {
                assert_eq!(mask & !active, 0, "a leaf was visited for an inactive ray");
                for (r, ray) in rays.iter().enumerate().filter(|(r, _)| mask & (1 << r) != 0) {
                    for &index in &items[first as usize..(first + count) as usize] {
                        if let Some(t) = ray_box(ray, &boxes[index as usize]) {
                            t_max[r] = t_max[r].min(t);
                        }
                    }
                }
            });
            // The rays of `mask` that cross one of the leaf's boxes.
            let blocked_in_leaf = |first: u32, count: u32, mask: u32| {
                assert_eq!(mask & !active, 0, "a leaf was visited for an inactive ray");
                (0..rays.len() as u32)
                    .filter(|&r| mask & (1 << r) != 0)
                    .filter(|&r| {
                        items[first as usize..(first + count) as usize]
                            .iter()
                            .any(|&index| ray_box(&rays[r as usize], &boxes[index as usize]).is_some())
                    })
                    .fold(0, |blocked, r| blocked | (1 << r))
            };
            let blocked = bvh.any_hit_packet(&rays, active, blocked_in_leaf);
            let blocked_farthest_first = bvh.any_hit_packet_farthest_first(&rays, active, blocked_in_leaf);
            assert_eq!(
                blocked_farthest_first, blocked,
                "packet {packet}: either order finds the same rays"
            );
            for (r, ray) in rays.iter().enumerate() {
                let expected = if active & (1 << r) == 0 {
                    f32::INFINITY
                } else {
                    boxes
                        .iter()
                        .filter_map(|b| ray_box(ray, b))
                        .fold(f32::INFINITY, f32::min)
                };
                checked += usize::from(expected.is_finite());
                assert_eq!(blocked & (1 << r) != 0, expected.is_finite(), "packet {packet} ray {r}");
                assert!(
                    closest[r] == expected || (closest[r] - expected).abs() < 1e-4,
                    "packet {packet} ray {r}: {} against {expected}",
                    closest[r]
                );
            }
        }
        assert!(checked > 1000, "most rays hit a box ({checked})");
    }
}
