//! CityEngine CGA's spellings that fnt writes differently or does not have, with what to
//! write instead. A CGA user's first hour is spent on these; a "did you mean" by edit
//! distance finds none of them (`roofHip` is nowhere near `roof_hip` in edits that count,
//! and `report` is one edit from `repeat`, which is wrong).

/// What fnt says of a CGA operation: its fnt spelling or how to do without it.
pub fn operation(name: &str) -> Option<&'static str> {
    Some(match name {
        "roofHip" => "CGA's `roofHip` is `roof_hip(angle [, overhang])` in fnt",
        "roofGable" => "CGA's `roofGable` is `roof_gable(angle [, overhang_x, overhang_y])` in fnt",
        "roofShed" => "CGA's `roofShed` is `roof_shed(angle [, edge_index])` in fnt",
        "roofPyramid" => "CGA's `roofPyramid` is `roof_pyramid(angle)` in fnt",
        "innerRectangle" | "innerRect" => "CGA's `innerRectangle(scope)` is `inner_rect()` in fnt",
        "primitiveCube" => "CGA's `primitiveCube()` is `i(\"box\")` in fnt (fitted to the scope)",
        "primitiveCylinder" => "CGA's `primitiveCylinder()` is `i(\"cylinder\")` in fnt (fitted to the scope)",
        "primitiveSphere" => "CGA's `primitiveSphere()` is `i(\"sphere\")` in fnt (fitted to the scope)",
        "primitiveQuad" => "CGA's `primitiveQuad()` is `rect(w, d)` in fnt (a footprint)",
        "primitiveDisk" => "CGA's `primitiveDisk()` is `circle(r)` in fnt (a footprint)",
        "setupProjection" | "projectUV" => {
            "CGA's `setupProjection(0, scope.xy, w, h)` and `projectUV(0)` are one step in fnt: `uv_project(xy, w, h)`"
        }
        "tileUV" | "scaleUV" => {
            "fnt projects texture coordinates itself, in world units: `uv(metres_per_tile)` sets the scale, \
             `uv_project(xy, w, h)` one plane for a shape and all its pieces"
        }
        "alignScopeToAxes" | "alignScopeToGeometry" | "rotateScope" => {
            "fnt has no scope alignment operations; turn the scope with `r(x, y, z)`"
        }
        "set" => "fnt's attrs are set from the outside (`--set`, presets, GIS lots); inside rules, pass values as rule parameters: `Floor(h) --> …`; \
                  CGA's `set(material.roughness, r)`, `set(material.metallic, m)` and `set(material.emissive.r, …)` are `roughness(r)`, \
                  `metallic(m)` and `emissive(\"#rrggbb\")`, and `set(material.color.r, …)` is `color(…)`",
        "convexify" | "splitArea" | "scatter" | "envelope" | "shapeL" | "shapeU" | "shapeO" | "cleanupGeometry" => {
            "fnt does not have this CGA operation"
        }
        _ => return None,
    })
}

/// What fnt says of a CGA field `base.field` (`split.index`, `comp.total`,
/// `geometry.area`), when `base` is not a name of the file.
pub fn field(base: &str, field: &str) -> Option<String> {
    let s = match (base, field) {
        ("split" | "comp", "index") => format!(
            "CGA's `{base}.index` is `index` in fnt, a name inside the block's entries: pass it on, as in \
             `{base}(…) {{ …: Piece(index) }}` and `Piece(i) --> …`"
        ),
        ("split" | "comp", "total") => format!(
            "CGA's `{base}.total` is `count` in fnt, a name inside the block's entries: pass it on, as in \
             `{base}(…) {{ …: Piece(index, count) }}`"
        ),
        ("geometry", "nFaces" | "nVertices" | "isClosedSurface" | "isClosed") => {
            let fnt = match field {
                "nFaces" => "n_faces",
                "nVertices" => "n_vertices",
                _ => "is_closed",
            };
            format!("CGA's `geometry.{field}` is `geometry.{fnt}` in fnt")
        }
        ("geometry", _) => "fnt's geometry queries are `geometry.area([top|bottom|side|front|back|left|right])`, \
                            `geometry.n_faces`, `geometry.n_vertices`, `geometry.height` and `geometry.is_closed`"
            .to_string(),
        ("initialShape", _) => "fnt has no `initialShape`; a GIS lot's properties set the attrs of the same \
                                names (`--lots`)"
            .to_string(),
        _ => return None,
    };
    Some(s)
}

#[cfg(test)]
mod tests {
    /// Every fnt operation a help line names exists (or is one the CGA issue adds).
    #[test]
    fn the_help_names_real_operations() {
        for name in
            ["roofHip", "roofGable", "roofShed", "roofPyramid", "primitiveCube", "primitiveQuad", "primitiveDisk"]
        {
            let help = super::operation(name).unwrap();
            let fnt_name = help.split('`').nth(3).unwrap();
            let op = fnt_name.split('(').next().unwrap();
            assert!(super::super::ops::OPS.iter().any(|o| o.name == op), "{name}: {op}");
        }
        assert!(super::operation("repeat").is_none());
        assert!(super::field("split", "index").unwrap().contains("`index`"));
        assert!(super::field("floor", "index").is_none());
    }
}
