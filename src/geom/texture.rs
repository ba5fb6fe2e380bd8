//! Procedural, seamless, deterministic textures (stone, marble, wood, lead, bronze).
