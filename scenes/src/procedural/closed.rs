//! Closed (watertight, welded) meshes for the escape test: rays that start
//! inside one must hit it. The core's stress tests build their meshes here too.

use glam::Vec3;
use std::collections::HashMap;

/// A closed triangle mesh with shared vertices, and a ball inside it that
/// ray origins are drawn from.
#[derive(Clone, Debug, Default)]
pub struct ClosedMesh {
    /// Name in reports.
    pub name: String,
    /// Vertex positions, each shared by every triangle that meets there.
    pub positions: Vec<Vec3>,
    /// Triangles (indices into `positions`).
    pub tris: Vec<[u32; 3]>,
    /// Centre of the origin region (inside the mesh).
    pub centre: Vec3,
    /// Edge of the origin cube around `centre` (well inside the mesh).
    pub extent: f32,
}

impl ClosedMesh {
    fn append(&mut self, o: &ClosedMesh) {
        let b = self.positions.len() as u32;
        self.positions.extend_from_slice(&o.positions);
        self.tris.extend(o.tris.iter().map(|t| t.map(|i| i + b)));
    }

    fn map(mut self, f: impl Fn(Vec3) -> Vec3) -> ClosedMesh {
        for p in &mut self.positions {
            *p = f(*p);
        }
        self
    }
}

/// A closed icosphere of radius 1 around the origin, `subdiv` times subdivided.
pub fn icosphere(subdiv: u32) -> ClosedMesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut pos: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdiv {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut m = |a: u32, b: u32, pos: &mut Vec<Vec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                pos.push(((pos[a as usize] + pos[b as usize]) * 0.5).normalize());
                pos.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(tris.len() * 4);
        for [a, b, c] in tris {
            let (ab, bc, ca) = (m(a, b, &mut pos), m(b, c, &mut pos), m(c, a, &mut pos));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        tris = next;
    }
    ClosedMesh { name: format!("icosphere-{subdiv}"), positions: pos, tris, centre: Vec3::ZERO, extent: 0.5 }
}

/// A closed axis-aligned box `[lo, hi]` whose faces are `n` x `n` grids of quads.
pub fn closed_box(lo: Vec3, hi: Vec3, n: u32) -> ClosedMesh {
    let mut m = ClosedMesh { name: format!("box-{n}"), centre: (lo + hi) * 0.5, extent: 0.5, ..Default::default() };
    let mut index: HashMap<[u32; 3], u32> = HashMap::new();
    let mut vert = |g: [u32; 3], m: &mut ClosedMesh| {
        *index.entry(g).or_insert_with(|| {
            let f = Vec3::new(g[0] as f32, g[1] as f32, g[2] as f32) / n as f32;
            m.positions.push(lo + (hi - lo) * f);
            m.positions.len() as u32 - 1
        })
    };
    for axis in 0..3 {
        for side in [0, n] {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            for i in 0..n {
                for j in 0..n {
                    let g = |di: u32, dj: u32| {
                        let mut g = [0u32; 3];
                        g[axis] = side;
                        g[u] = i + di;
                        g[v] = j + dj;
                        g
                    };
                    let (a, b, c, d) =
                        (vert(g(0, 0), &mut m), vert(g(1, 0), &mut m), vert(g(1, 1), &mut m), vert(g(0, 1), &mut m));
                    m.tris.push([a, b, c]);
                    m.tris.push([a, c, d]);
                }
            }
        }
    }
    m
}

/// The escape test's meshes, as in the core's watertightness stress test:
/// icospheres of 20, 1280 and 5120 triangles, a box of 8x8 quads per face,
/// and a room (a closed box) holding two closed blocks, origins above them.
pub fn escape_meshes() -> Vec<ClosedMesh> {
    let mut room = closed_box(Vec3::ZERO, Vec3::splat(5.56), 3);
    room.append(&closed_box(Vec3::new(1.3, 0.0, 0.65), Vec3::new(2.9, 1.65, 2.25), 1));
    room.append(&closed_box(Vec3::new(2.65, 0.0, 2.95), Vec3::new(4.25, 3.3, 4.55), 1));
    room.name = "room".into();
    room.centre = Vec3::new(0.7, 4.5, 0.4);
    let c3 = Vec3::new(0.3, -0.2, 0.1);
    let mut ico3 = icosphere(3).map(|p| p * 1.7 + c3);
    ico3.centre = c3;
    let mut b8 = closed_box(Vec3::splat(-1.0), Vec3::new(2.0, 1.0, 3.0), 8);
    b8.centre = Vec3::splat(0.5);
    vec![icosphere(0), ico3, icosphere(4), b8, room]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meshes_are_closed() {
        // Closed and consistently welded: every edge is shared by exactly two triangles.
        for m in escape_meshes() {
            let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
            for t in &m.tris {
                for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                    *edges.entry((a.min(b), a.max(b))).or_default() += 1;
                }
            }
            assert!(edges.values().all(|&n| n == 2), "{}", m.name);
        }
    }
}
