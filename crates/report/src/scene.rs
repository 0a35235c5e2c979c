//! 3-D thumbnails of packings: orthographic projection of convex polyhedra and of spheres with
//! a painter's algorithm, cell edges in black.
//!
//! Input is plain geometry in the lab frame (lengths in V_p^(1/3)): per grain its face polygons
//! and a colour index. Each grain is convex, so after culling the faces that point away from
//! the viewer its visible faces do not overlap each other; grains are painted far to near by
//! the depth of their centroid (exact for separated convex grains, and close enough for the
//! small overlaps of a soft packing). A face's outward normal is taken by Newell's formula and
//! oriented away from the grain centroid, so the vertex order given need not be consistent.
//! A sphere projects orthographically to a disc of its own radius about its projected centre;
//! for equal spheres that do not overlap, the one whose centre is nearer is in front wherever
//! their discs overlap, so the same far-to-near order is exact for them.

use plotters::prelude::*;

use crate::canvas::Area;
use crate::error::FigureError;

/// The body of one grain, lab frame, lengths in V_p^(1/3).
#[derive(Debug, Clone, PartialEq)]
pub enum SceneBody {
    /// A convex polyhedron: each face its vertices in order around the face (either
    /// orientation), and optionally a colour index per face (overrides the grain's colour;
    /// empty = unused).
    Polyhedron { faces: Vec<Vec<[f64; 3]>>, face_colours: Vec<usize> },
    /// A sphere (the validation scene): drawn as the disc of its orthographic projection,
    /// shaded towards the light.
    Sphere { centre: [f64; 3], radius: f64 },
}

/// One grain: its body and colour index.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneGrain {
    pub body: SceneBody,
    /// Colour index of the grain into the figure's thumbnail palette (e.g. a cluster-size bin).
    pub colour: usize,
}

impl SceneGrain {
    /// A polyhedral grain of one colour.
    pub fn polyhedron(faces: Vec<Vec<[f64; 3]>>, colour: usize) -> Self {
        SceneGrain { body: SceneBody::Polyhedron { faces, face_colours: Vec::new() }, colour }
    }
    /// A polyhedral grain coloured face by face (`face_colours[i]` for face i).
    pub fn polyhedron_by_face(faces: Vec<Vec<[f64; 3]>>, face_colours: Vec<usize>) -> Self {
        SceneGrain { body: SceneBody::Polyhedron { faces, face_colours }, colour: 0 }
    }
    /// A sphere of radius `radius` centred at `centre` (V_p^(1/3)).
    pub fn sphere(centre: [f64; 3], radius: f64, colour: usize) -> Self {
        SceneGrain { body: SceneBody::Sphere { centre, radius }, colour }
    }
    /// Centroid used for the painter's order: the mean vertex, or the sphere's centre.
    fn centre(&self) -> V3 {
        match &self.body {
            SceneBody::Polyhedron { faces, .. } => centroid(faces.iter().flatten().copied()),
            SceneBody::Sphere { centre, .. } => *centre,
        }
    }
}

/// A packing to draw: grains and the periodic cell.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    pub grains: Vec<SceneGrain>,
    /// The three lattice vectors a_1, a_2, a_3 (columns of the cell matrix h), lab frame,
    /// V_p^(1/3); `None` = no cell drawn.
    pub lattice: Option<[[f64; 3]; 3]>,
    /// Lab position of the cell corner the lattice vectors start from.
    pub origin: [f64; 3],
}

/// Viewing direction: the viewer sits along (cos e cos a, cos e sin a, sin e) with z up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Azimuth a about z from +x, degrees.
    pub azimuth_deg: f64,
    /// Elevation e above the xy plane, degrees.
    pub elevation_deg: f64,
}

impl Default for View {
    /// A three-quarter view (a = 30°, e = 22°) that shows three faces of a cubic cell.
    fn default() -> Self {
        View { azimuth_deg: 30.0, elevation_deg: 22.0 }
    }
}

type V3 = [f64; 3];
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn norm(a: V3) -> V3 {
    let l = dot(a, a).sqrt();
    if l > 0.0 {
        [a[0] / l, a[1] / l, a[2] / l]
    } else {
        a
    }
}

/// Camera frame: (right, up, towards-viewer) unit vectors.
pub fn camera(view: &View) -> (V3, V3, V3) {
    let (a, e) = (view.azimuth_deg.to_radians(), view.elevation_deg.to_radians());
    let d = [e.cos() * a.cos(), e.cos() * a.sin(), e.sin()];
    // z x d normalized, written out so that it stays defined when looking straight down.
    let right = [-a.sin(), a.cos(), 0.0];
    let up = cross(d, right);
    (right, up, d)
}

/// Newell normal of a polygon (not normalized; zero for a degenerate polygon).
fn newell(poly: &[V3]) -> V3 {
    let mut n = [0.0; 3];
    for i in 0..poly.len() {
        let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
        n[0] += (p[1] - q[1]) * (p[2] + q[2]);
        n[1] += (p[2] - q[2]) * (p[0] + q[0]);
        n[2] += (p[0] - q[0]) * (p[1] + q[1]);
    }
    n
}

fn centroid(pts: impl Iterator<Item = V3>) -> V3 {
    let (mut c, mut k) = ([0.0; 3], 0.0);
    for p in pts {
        c = [c[0] + p[0], c[1] + p[1], c[2] + p[2]];
        k += 1.0;
    }
    if k > 0.0 {
        [c[0] / k, c[1] / k, c[2] / k]
    } else {
        c
    }
}

/// Faces with n.d below this (n unit normal, d unit view direction) are culled as edge-on:
/// rounding of cos(90 deg) is ~1e-16, any visible face has n.d well above 1e-9.
const EDGE_ON: f64 = 1e-9;

/// A projected outline: a face polygon or a sphere's disc, in (right, up) screen coordinates
/// (V_p^(1/3)).
#[derive(Debug, Clone, PartialEq)]
pub enum Flat {
    Polygon(Vec<(f64, f64)>),
    Disc { centre: (f64, f64), radius: f64 },
}

/// A visible face or disc ready to paint: outline, colour index, brightness factor.
#[derive(Debug, Clone, PartialEq)]
pub struct Projected {
    pub flat: Flat,
    pub colour: usize,
    /// Lambert shading factor in [0.45, 1] (a disc: the factor of its rim; it brightens
    /// towards the light).
    pub shade: f64,
}

impl Projected {
    /// Screen points bounding the outline (a disc: its four extreme points).
    fn extent(&self) -> Vec<(f64, f64)> {
        match &self.flat {
            Flat::Polygon(p) => p.clone(),
            Flat::Disc { centre: (x, y), radius: r } => vec![(x - r, y - r), (x + r, y + r)],
        }
    }
}

/// Shade of a sphere's rim, and the brightness it rises to at the highlight.
const SPHERE_RIM_SHADE: f64 = 0.62;

/// Check the scene (faces of at least 3 finite vertices, face colours matching faces, finite
/// sphere centres and positive radii) and return what is visible in painting order (far grains
/// first).
pub fn project(scene: &Scene, view: &View, figure: &str) -> Result<Vec<Projected>, FigureError> {
    let (right, up, d) = camera(view);
    let light = norm([
        d[0] + 0.4 * up[0] + 0.3 * right[0],
        d[1] + 0.4 * up[1] + 0.3 * right[1],
        d[2] + 0.4 * up[2] + 0.3 * right[2],
    ]);
    let bad = |what: String| FigureError::BadPolygon { figure: figure.into(), what };
    let mut order: Vec<(f64, usize)> = Vec::with_capacity(scene.grains.len());
    for (gi, g) in scene.grains.iter().enumerate() {
        match &g.body {
            SceneBody::Polyhedron { faces, face_colours } => {
                if !face_colours.is_empty() && face_colours.len() != faces.len() {
                    return Err(bad(format!(
                        "grain {gi}: {} face colours for {} faces",
                        face_colours.len(),
                        faces.len()
                    )));
                }
                for (fi, f) in faces.iter().enumerate() {
                    if f.len() < 3 || f.iter().any(|p| p.iter().any(|c| !c.is_finite())) {
                        return Err(bad(format!(
                            "grain {gi} face {fi}: needs at least 3 finite vertices, has {}",
                            f.len()
                        )));
                    }
                }
            }
            SceneBody::Sphere { centre, radius } => {
                if centre.iter().any(|c| !c.is_finite()) || !(radius.is_finite() && *radius > 0.0) {
                    return Err(bad(format!("grain {gi}: sphere needs a finite centre and a positive radius, has radius {radius}")));
                }
            }
        }
        order.push((dot(g.centre(), d), gi));
    }
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut out = Vec::new();
    for &(_, gi) in &order {
        let g = &scene.grains[gi];
        match &g.body {
            SceneBody::Sphere { centre, radius } => {
                out.push(Projected {
                    flat: Flat::Disc {
                        centre: (dot(*centre, right), dot(*centre, up)),
                        radius: *radius,
                    },
                    colour: g.colour,
                    shade: SPHERE_RIM_SHADE,
                });
            }
            SceneBody::Polyhedron { faces, face_colours } => {
                let c = g.centre();
                for (fi, f) in faces.iter().enumerate() {
                    let mut n = norm(newell(f));
                    if dot(n, sub(centroid(f.iter().copied()), c)) < 0.0 {
                        n = [-n[0], -n[1], -n[2]];
                    }
                    // Edge-on faces (|n.d| at rounding level) cover no area; skip them with the back faces.
                    if dot(n, d) <= EDGE_ON {
                        continue;
                    }
                    let colour = if face_colours.is_empty() { g.colour } else { face_colours[fi] };
                    let shade = 0.45 + 0.55 * dot(n, light).max(0.0);
                    out.push(Projected {
                        flat: Flat::Polygon(
                            f.iter().map(|&p| (dot(p, right), dot(p, up))).collect(),
                        ),
                        colour,
                        shade,
                    });
                }
            }
        }
    }
    Ok(out)
}

/// The 12 edges of the cell parallelepiped, projected.
fn cell_edges(scene: &Scene, view: &View) -> Vec<[(f64, f64); 2]> {
    let Some(a) = scene.lattice else { return Vec::new() };
    let (right, up, _) = camera(view);
    let corner = |i: usize, j: usize, k: usize| {
        let p: V3 = std::array::from_fn(|c| {
            scene.origin[c] + i as f64 * a[0][c] + j as f64 * a[1][c] + k as f64 * a[2][c]
        });
        (dot(p, right), dot(p, up))
    };
    let mut e = Vec::with_capacity(12);
    for u in 0..2 {
        for v in 0..2 {
            e.push([corner(0, u, v), corner(1, u, v)]);
            e.push([corner(u, 0, v), corner(u, 1, v)]);
            e.push([corner(u, v, 0), corner(u, v, 1)]);
        }
    }
    e
}

/// Draw `scene` fitted into `area` (aspect preserved). Colour index i maps to `palette[i]`
/// (grey if out of range).
pub fn draw_scene(
    area: &Area,
    scene: &Scene,
    palette: &[RGBColor],
    view: &View,
    figure: &str,
) -> Result<(), FigureError> {
    let derr = |e: &dyn std::fmt::Display| FigureError::Draw {
        figure: figure.into(),
        message: e.to_string(),
    };
    let faces = project(scene, view, figure)?;
    let edges = cell_edges(scene, view);
    let (w, h) = area.dim_in_pixel();
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (x, y) in faces.iter().flat_map(Projected::extent).chain(edges.iter().flatten().copied()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        area.draw(&Text::new(
            "no data",
            (w as i32 / 2 - 25, h as i32 / 2),
            ("sans-serif", 14).into_font(),
        ))
        .map_err(|e| derr(&e))?;
        return Ok(());
    }
    let span = (x1 - x0).max(y1 - y0).max(1e-12);
    let scale = (w.min(h) as f64 - 4.0).max(1.0) / span;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let px = |(x, y): (f64, f64)| -> (i32, i32) {
        (
            (w as f64 / 2.0 + (x - cx) * scale).round() as i32,
            (h as f64 / 2.0 - (y - cy) * scale).round() as i32,
        )
    };
    let shaded = |base: RGBColor, f: f64| {
        let f = f.clamp(0.0, 1.0);
        RGBColor(
            (base.0 as f64 * f).round() as u8,
            (base.1 as f64 * f).round() as u8,
            (base.2 as f64 * f).round() as u8,
        )
    };
    let outline = ShapeStyle::from(RGBColor(30, 30, 30).mix(0.6)).stroke_width(1);
    for f in &faces {
        let base = palette.get(f.colour).copied().unwrap_or(RGBColor(160, 160, 160));
        match &f.flat {
            Flat::Polygon(poly) => {
                let pts: Vec<(i32, i32)> = poly.iter().map(|&p| px(p)).collect();
                area.draw(&Polygon::new(pts.clone(), shaded(base, f.shade).filled()))
                    .map_err(|e| derr(&e))?;
                let mut closed = pts;
                closed.push(closed[0]);
                area.draw(&PathElement::new(closed, outline)).map_err(|e| derr(&e))?;
            }
            Flat::Disc { centre, radius } => {
                // Rim, then two discs shifted towards the light (up and right on screen) that
                // brighten to full colour: a three-step Lambert look without gradients.
                let r = (radius * scale).max(1.0);
                let c = px(*centre);
                area.draw(&Circle::new(c, r.round() as i32, shaded(base, f.shade).filled()))
                    .map_err(|e| derr(&e))?;
                area.draw(&Circle::new(c, r.round() as i32, outline)).map_err(|e| derr(&e))?;
                for (k, (frac, off)) in [(0.68, 0.2), (0.34, 0.38)].into_iter().enumerate() {
                    let shade = f.shade + (1.0 - f.shade) * (k + 1) as f64 / 2.0;
                    let ck = (
                        c.0 + (off * r * 0.6).round() as i32,
                        c.1 - (off * r * 0.8).round() as i32,
                    );
                    area.draw(&Circle::new(
                        ck,
                        (frac * r).round().max(1.0) as i32,
                        shaded(base, shade).filled(),
                    ))
                    .map_err(|e| derr(&e))?;
                }
            }
        }
    }
    for [a, b] in edges {
        area.draw(&PathElement::new(vec![px(a), px(b)], BLACK.stroke_width(2)))
            .map_err(|e| derr(&e))?;
    }
    Ok(())
}

/// Faces of the axis-aligned cube of unit edge (unit volume) centred at `c` (lab frame,
/// V_p^(1/3)). The winding is not consistent from face to face: [`project`] orients each face
/// from the grain centroid, so any order around the face will do.
pub fn unit_cube_faces(c: [f64; 3]) -> Vec<Vec<[f64; 3]>> {
    let v = |x: f64, y: f64, z: f64| [c[0] + x - 0.5, c[1] + y - 0.5, c[2] + z - 0.5];
    vec![
        vec![v(0., 0., 0.), v(0., 1., 0.), v(1., 1., 0.), v(1., 0., 0.)],
        vec![v(0., 0., 1.), v(1., 0., 1.), v(1., 1., 1.), v(0., 1., 1.)],
        vec![v(0., 0., 0.), v(1., 0., 0.), v(1., 0., 1.), v(0., 0., 1.)],
        vec![v(0., 1., 0.), v(1., 1., 0.), v(1., 1., 1.), v(0., 1., 1.)],
        vec![v(0., 0., 0.), v(0., 0., 1.), v(0., 1., 1.), v(0., 1., 0.)],
        vec![v(1., 0., 0.), v(1., 1., 0.), v(1., 1., 1.), v(1., 0., 1.)],
    ]
}

/// Lab-frame faces of a convex polyhedron given by vertices and faces as index loops.
pub fn faces_from_indices(
    vertices: &[[f64; 3]],
    faces: &[Vec<usize>],
    figure: &str,
) -> Result<Vec<Vec<[f64; 3]>>, FigureError> {
    faces
        .iter()
        .enumerate()
        .map(|(fi, f)| {
            f.iter()
                .map(|&i| {
                    vertices.get(i).copied().ok_or_else(|| FigureError::BadPolygon {
                        figure: figure.into(),
                        what: format!(
                            "face {fi} refers to vertex {i}, there are {}",
                            vertices.len()
                        ),
                    })
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Unit cube centred at c; its faces are wound inconsistently, which the projection must
    /// cope with.
    pub(crate) fn cube(c: V3, colour: usize) -> SceneGrain {
        SceneGrain::polyhedron(unit_cube_faces(c), colour)
    }

    #[test]
    fn a_cube_shows_three_faces_from_a_generic_view() {
        let s = Scene { grains: vec![cube([0.0; 3], 0)], lattice: None, origin: [0.0; 3] };
        let p = project(&s, &View::default(), "t").unwrap();
        assert_eq!(p.len(), 3, "a cube seen from a generic direction shows 3 faces");
        // Looking straight down z: only the top face.
        let top = project(&s, &View { azimuth_deg: 0.0, elevation_deg: 90.0 }, "t");
        assert_eq!(top.unwrap().len(), 1, "seen from straight above only the top face shows");
    }

    #[test]
    fn painter_order_far_to_near() {
        let view = View::default();
        let (_, _, d) = camera(&view);
        let near = [3.0 * d[0], 3.0 * d[1], 3.0 * d[2]];
        let s = Scene {
            grains: vec![cube(near, 1), cube([0.0; 3], 2)],
            lattice: None,
            origin: [0.0; 3],
        };
        let p = project(&s, &view, "t").unwrap();
        assert_eq!(p.len(), 6);
        assert!(p[..3].iter().all(|f| f.colour == 2), "the far cube is painted first");
        assert!(p[3..].iter().all(|f| f.colour == 1));
    }

    #[test]
    fn bad_faces_are_typed_errors() {
        let mut g = cube([0.0; 3], 0);
        if let SceneBody::Polyhedron { faces, .. } = &mut g.body {
            faces[0].truncate(2);
        }
        let s = Scene { grains: vec![g], ..Default::default() };
        assert!(matches!(project(&s, &View::default(), "t"), Err(FigureError::BadPolygon { .. })));
        for radius in [0.0, -1.0, f64::NAN] {
            let s = Scene {
                grains: vec![SceneGrain::sphere([0.0; 3], radius, 0)],
                ..Default::default()
            };
            assert!(
                matches!(project(&s, &View::default(), "t"), Err(FigureError::BadPolygon { .. })),
                "radius {radius}"
            );
        }
        let e = faces_from_indices(&[[0.0; 3]], &[vec![0, 1, 2]], "t").unwrap_err();
        assert!(matches!(e, FigureError::BadPolygon { .. }));
    }

    #[test]
    fn cell_has_twelve_edges() {
        let s = Scene {
            grains: vec![],
            lattice: Some([[2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.0]]),
            origin: [0.0; 3],
        };
        assert_eq!(cell_edges(&s, &View::default()).len(), 12);
    }

    #[test]
    fn spheres_project_to_discs_of_their_radius() {
        let view = View::default();
        let (right, up, d) = camera(&view);
        let c = [1.0, 2.0, 3.0];
        let near = [c[0] + 2.0 * d[0], c[1] + 2.0 * d[1], c[2] + 2.0 * d[2]];
        let s = Scene {
            grains: vec![SceneGrain::sphere(near, 0.3, 1), SceneGrain::sphere(c, 0.62, 2)],
            lattice: None,
            origin: [0.0; 3],
        };
        let p = project(&s, &view, "t").unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(p[0].colour, 2, "the far sphere is painted first");
        match p[0].flat {
            Flat::Disc { centre, radius } => {
                assert_eq!(radius, 0.62);
                assert!(
                    (centre.0 - dot(c, right)).abs() < 1e-12
                        && (centre.1 - dot(c, up)).abs() < 1e-12
                );
            }
            _ => panic!("a sphere is a disc"),
        }
    }

    #[test]
    fn sphere_scene_draws_one_rim_per_sphere() {
        let grains: Vec<SceneGrain> =
            (0..5).map(|i| SceneGrain::sphere([i as f64, 0.0, 0.0], 0.4, i)).collect();
        let s = Scene {
            grains,
            lattice: Some([[5.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
            origin: [-0.5, -0.5, -0.5],
        };
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (300, 200)).into_drawing_area();
            draw_scene(&root, &s, &crate::canvas::PALETTE, &View::default(), "t").unwrap();
            root.present().unwrap();
        }
        // Per sphere: filled rim, its outline, two highlight discs.
        assert_eq!(svg.matches("<circle").count(), 5 * 4);
    }
}
