//! The one mechanism that turns the shading flags, known per scene at run
//! time, into the const parameters [`super::shade::shade`] is compiled
//! with: [`ShadeFlags::specialise`] makes one flag const at a time, so the
//! sixteen specialisations come out of four two-way branches.

/// What [`super::shade::shade`] can leave out, as run-time flags: each
/// `false` compiles its work away.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShadeFlags {
    /// The light loop and its shadow rays.
    pub lights: bool,
    /// Texcoord interpolation and texel fetches.
    pub textures: bool,
    /// Reflectivity lookups and mirror bounces.
    pub reflections: bool,
    /// Vertex-normal interpolation (otherwise geometric normals).
    pub vertex_normals: bool,
}

/// A kernel compiled once per combination of the shading flags: what
/// [`ShadeFlags::specialise`] runs. The implementing struct carries the
/// kernel's arguments.
pub trait Specialised {
    /// What the kernel returns.
    type Output;
    /// Runs the kernel with the flags as const parameters, in the order of
    /// [`super::shade::shade`]'s: lights, textures, reflections, vertex
    /// normals.
    fn run<const LIGHTS: bool, const TEX: bool, const REFL: bool, const VNORM: bool>(self) -> Self::Output;
}

impl ShadeFlags {
    /// Runs `kernel` specialised for these flags.
    #[inline]
    pub fn specialise<K: Specialised>(self, kernel: K) -> K::Output {
        #[inline(always)]
        fn tex<K: Specialised, const L: bool>(f: ShadeFlags, k: K) -> K::Output {
            if f.textures {
                refl::<K, L, true>(f, k)
            } else {
                refl::<K, L, false>(f, k)
            }
        }
        #[inline(always)]
        fn refl<K: Specialised, const L: bool, const X: bool>(f: ShadeFlags, k: K) -> K::Output {
            if f.reflections {
                vnorm::<K, L, X, true>(f, k)
            } else {
                vnorm::<K, L, X, false>(f, k)
            }
        }
        #[inline(always)]
        fn vnorm<K: Specialised, const L: bool, const X: bool, const R: bool>(f: ShadeFlags, k: K) -> K::Output {
            if f.vertex_normals {
                k.run::<L, X, R, true>()
            } else {
                k.run::<L, X, R, false>()
            }
        }
        if self.lights {
            tex::<K, true>(self, kernel)
        } else {
            tex::<K, false>(self, kernel)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Echo;
    impl Specialised for Echo {
        type Output = [bool; 4];
        fn run<const L: bool, const X: bool, const R: bool, const N: bool>(self) -> [bool; 4] {
            [L, X, R, N]
        }
    }

    #[test]
    fn every_combination_of_flags_reaches_its_own_specialisation() {
        for bits in 0..16u32 {
            let b = [0, 1, 2, 3].map(|i| bits >> i & 1 != 0);
            let f = ShadeFlags { lights: b[0], textures: b[1], reflections: b[2], vertex_normals: b[3] };
            assert_eq!(f.specialise(Echo), b, "{f:?}");
        }
    }
}
