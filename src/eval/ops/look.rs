//! What a shape looks like and says: `color`, `material`, `uv` set its look (interned,
//! so equal looks share an id), `label` names it, `print` writes a line.

use super::{bad, string, Ctx, Frame, State};
use crate::diag::Diagnostic;
use crate::eval::ir::*;
use crate::eval::Value;
use crate::lang::codes::Code;

/// `color("#rrggbb")` or `color(r, g, b)` with 0..1 components.
pub(super) fn color<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let mut look = cx.tree().looks[st.look as usize].clone();
    look.color = rgb(cx, op, st, fr, "color")?;
    st.look = cx.look_id(look);
    Ok(())
}

/// `emissive("#rrggbb")` or `emissive(r, g, b)`: the light the surface gives off itself
/// (glTF's emissiveFactor), sRGB; black is none.
pub(super) fn emissive<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let mut look = cx.tree().looks[st.look as usize].clone();
    look.emissive = rgb(cx, op, st, fr, "emissive")?;
    st.look = cx.look_id(look);
    Ok(())
}

/// `roughness(r)` and `metallic(m)`, each from 0 to 1: they replace the material's own
/// factor (a procedural texture's, or 0.8 rough and not metallic for a plain colour).
pub(super) fn factor<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let e = &op.args[0];
    let v = cx.num(e, st, &fr)?;
    let what = if op.kind == OpKind::Metallic { "metallic" } else { "roughness" };
    if !(0.0..=1.0).contains(&v) {
        return Err(bad(e.span, format!("{what} is a factor from 0 to 1, got {}", crate::eval::value::fmt_num(v)))
            .with_help(if op.kind == OpKind::Metallic {
                "0 is a dielectric (stone, paint), 1 a bare metal"
            } else {
                "0 is a mirror-smooth surface, 1 a fully rough one"
            }));
    }
    let mut look = cx.tree().looks[st.look as usize].clone();
    if op.kind == OpKind::Metallic {
        look.metallic = Some(v as f32);
    } else {
        look.roughness = Some(v as f32);
    }
    st.look = cx.look_id(look);
    Ok(())
}

/// The colour of `color(…)` or `emissive(…)`: `"#rrggbb"` or three 0..1 components.
fn rgb<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &State, fr: Frame, what: &str) -> Result<[f32; 3], Diagnostic> {
    let a = &op.args;
    Ok(if a.len() == 3 {
        let mut c = [0.0; 3];
        for i in 0..3 {
            let v = cx.num(&a[i], st, &fr)?;
            // Past 1 (or below 0) clamps, as glTF's factors do; an infinity is not a
            // brightness but a runaway, refused as NaN is.
            if !v.is_finite() {
                return Err(Diagnostic::error(
                    Code::Color,
                    a[i].span,
                    format!(
                        "a colour component must be a finite number (0 to 1), got {}",
                        crate::eval::value::fmt_num(v)
                    ),
                )
                .with_label("this is not finite")
                .with_help(format!("write {what}(r, g, b) with components from 0 to 1")));
            }
            c[i] = v.clamp(0.0, 1.0) as f32;
        }
        c
    } else if a.len() == 1 {
        // A literal colour (the usual case) is parsed where it is written, with no copy.
        if let ExprKind::Const(Value::Str(s)) = &a[0].kind {
            if let Some(c) = parse_hex(s) {
                return Ok(c);
            }
        }
        let s = string(cx, &a[0], st, &fr)?;
        parse_hex(&s).ok_or_else(|| {
            Diagnostic::error(Code::Color, a[0].span, format!("`{s}` is not a colour"))
                .with_help(format!("write a colour as \"#rrggbb\" or as {what}(r, g, b) with 0..1 components"))
        })?
    } else {
        return Err(bad(op.span, format!("{what} takes \"#rrggbb\" or three numbers")));
    })
}

/// `material("marble2")` or `material("marble", 2)`: a procedural texture and variant.
pub(super) fn material<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let full = string(cx, &a[0], st, &fr)?;
    // "marble2" is material("marble", 2).
    let digits = full.len() - full.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    let (name, suffix) = full.split_at(full.len() - digits);
    let kind = crate::geom::texture::TextureKind::from_name(name).ok_or_else(|| {
        Diagnostic::error(Code::Material, a[0].span, format!("unknown material `{full}`"))
            .with_help("materials: stone, marble, wood, lead, bronze, with an optional variant (\"marble2\")")
    })?;
    let variant = match a.get(1) {
        None if !suffix.is_empty() => suffix.parse::<u32>().unwrap_or(1).max(1),
        Some(e) => {
            let v = cx.num(e, st, &fr)?;
            if v < 1.0 || v.fract() != 0.0 || v > 64.0 {
                return Err(Diagnostic::error(
                    Code::Material,
                    e.span,
                    format!("a material variant is a whole number from 1, got {}", crate::eval::value::fmt_num(v)),
                ));
            }
            v as u32
        }
        None => 1,
    };
    let mut look = cx.tree().looks[st.look as usize].clone();
    look.texture = Some((kind, variant));
    look.image = None;
    look.color = [1.0, 1.0, 1.0];
    st.look = cx.look_id(look);
    Ok(())
}

/// `uv(metres per tile)`
pub(super) fn uv<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let s = cx.num(&a[0], st, &fr)?;
    if !(s > 0.0 && s.is_finite()) {
        return Err(bad(a[0].span, "uv scale must be a positive number of metres per texture tile"));
    }
    let mut look = cx.tree().looks[st.look as usize].clone();
    look.uv_scale = s as f32;
    // The last of `uv` and `uv_project` decides.
    look.projection = None;
    st.look = cx.look_id(look);
    Ok(())
}

/// `texture("bricks.jpg")`: a PNG or JPEG image for the base colour, found like an
/// asset (relative to the rule file, through the read policy), checked from its header.
pub(super) fn texture<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let e = &op.args[0];
    let name = string(cx, e, st, &fr)?;
    let rs = cx.ruleset();
    let refused =
        |what: String| Diagnostic::error(Code::Texture, e.span, format!("cannot use the image `{name}`: {what}"));
    if !crate::lang::ops::texture_name_ok(&name) {
        return Err(refused("an image texture is a .png, .jpg or .jpeg file".into())
            .with_help("the procedural textures are `material(\"stone\" | \"marble\" | …)`"));
    }
    let full = crate::fs::asset_path(rs.sources.read_policy(), &rs.base_dir, &name).map_err(|err| match err {
        crate::fs::ReadError::NotFound(_) => {
            Diagnostic::error(Code::Texture, e.span, format!("image `{name}` not found"))
                .with_label(format!("looked for {}", rs.base_dir.join(&name).display()))
                .with_help("image paths are relative to the rule file")
        }
        other => {
            let d = refused(other.to_string());
            match other.help() {
                Some(h) => d.with_help(h),
                None => d,
            }
        }
    })?;
    let own;
    let policy = match rs.sources.read_policy() {
        Some(p) => p,
        None => {
            own = crate::fs::ReadPolicy::new(&rs.base_dir, crate::fs::DEFAULT_MAX_READ_BYTES)
                .map_err(|err| refused(err.to_string()))?;
            &own
        }
    };
    let image = crate::geom::image_file::load(&full, policy).map_err(|what| refused(format!("it {what}")))?;
    let mut look = cx.tree().looks[st.look as usize].clone();
    look.image = Some(image);
    look.texture = None;
    look.color = [1.0, 1.0, 1.0];
    st.look = cx.look_id(look);
    Ok(())
}

/// `uv_project(xy | xz | yz, tile_u, tile_v [, offset_u, offset_v])`: CGA's
/// `setupProjection` and `projectUV` in one. The plane is the scope's own, set here; the
/// shape's and all its descendants' UVs are read off it, so the pieces of a split line up.
pub(super) fn uv_project<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let a = &op.args;
    let axes = match super::word(&a[0])? {
        crate::lang::words::Word::Axes([true, true, false]) => [0, 1],
        crate::lang::words::Word::Axes([true, false, true]) => [0, 2],
        crate::lang::words::Word::Axes([false, true, true]) => [1, 2],
        _ => return Err(bad(a[0].span, "uv_project takes the plane xy, xz or yz")),
    };
    let mut tile = [0.0f32; 2];
    for (t, e) in tile.iter_mut().zip(&a[1..3]) {
        let v = cx.num(e, st, &fr)?;
        if !(v.is_finite() && v != 0.0 && v.abs() <= 1e6) {
            return Err(bad(
                e.span,
                format!("a tile size is a length in metres, not zero, got {}", crate::eval::value::fmt_num(v)),
            )
            .with_help(
                "write the size one repeat of the image covers, e.g. uv_project(xy, 2, 1.5); a negative one mirrors it",
            ));
        }
        *t = v as f32;
    }
    let mut offset = [0.0f32; 2];
    for (i, e) in a.iter().skip(3).enumerate() {
        let v = cx.num(e, st, &fr)?;
        if !(v.is_finite() && v.abs() <= 1e6) {
            return Err(bad(
                e.span,
                format!("an offset is a length in metres, got {}", crate::eval::value::fmt_num(v)),
            ));
        }
        offset[i] = v as f32 / tile[i];
    }
    let world = st.scope.axes();
    let mut look = cx.tree().looks[st.look as usize].clone();
    look.projection = Some(crate::eval::tree::UvProjection {
        origin: st.scope.origin,
        u: world[axes[0]] / tile[0],
        v: world[axes[1]] / tile[1],
        offset,
    });
    st.look = cx.look_id(look);
    Ok(())
}

/// `label("name")`
pub(super) fn label<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let s = string(cx, &op.args[0], st, &fr)?;
    st.label = cx.intern_label(&s, op.span)?;
    Ok(())
}

/// `print(value)`: a line `file:line:col: value`.
pub(super) fn print<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let v = cx.eval(&op.args[0], st, &fr)?;
    let place = match cx.ruleset().sources.get(op.span.file) {
        Some(f) => {
            let (l, c) = f.line_col(op.span.start);
            format!("{}:{l}:{c}", f.name)
        }
        None => String::new(),
    };
    let text = match &v {
        Value::Str(s) => s.to_string(),
        other => other.to_string(),
    };
    cx.print(format!("{place}: {text}"), op.span)
}

/// `report(name, value)`: records a number under a name. The value must be finite, so
/// that a sum stays a number (JSON has no NaN).
pub(super) fn report<'r>(cx: &mut impl Ctx<'r>, op: &'r Op, st: &mut State, fr: Frame) -> Result<(), Diagnostic> {
    let name = match cx.eval(&op.args[0], st, &fr)? {
        Value::Str(s) => s,
        other => {
            return Err(Diagnostic::error(
                Code::Type,
                op.args[0].span,
                format!("a report's name must be a string, found {other}"),
            )
            .with_help("write `report(\"windows\", 1)`"))
        }
    };
    if name.is_empty() {
        return Err(bad(op.args[0].span, "a report's name must not be empty"));
    }
    let value = cx.num(&op.args[1], st, &fr)?;
    if !value.is_finite() {
        return Err(bad(op.args[1].span, format!("a report's value must be a finite number, found {value}")));
    }
    cx.report(name, value, op.span)
}

/// Parses `#rgb` / `#rrggbb` into sRGB components.
pub fn parse_hex(s: &str) -> Option<[f32; 3]> {
    let h = s.strip_prefix('#')?;
    let mut digits = [0u32; 6];
    let mut n = 0;
    for c in h.chars() {
        let d = c.to_digit(16)?;
        // Seven digits or more is no colour, whatever follows.
        *digits.get_mut(n)? = d;
        n += 1;
    }
    let (r, g, b) = match n {
        3 => (digits[0] * 17, digits[1] * 17, digits[2] * 17),
        6 => (digits[0] * 16 + digits[1], digits[2] * 16 + digits[3], digits[4] * 16 + digits[5]),
        _ => return None,
    };
    Some([r as f32 / 255.0, g as f32 / 255.0, b as f32 / 255.0])
}
