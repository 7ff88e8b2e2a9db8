;; A component exporting `dexter:probe/probe@0.1.0`, for the sandbox tests:
;; `spin(n)` counts to `n`, `forever()` never returns, `grow(pages)` grows
;; its memory.
(component
  (core module $m
    (memory (export "memory") 1)
    (func (export "spin") (param i64) (result i64)
      (local $i i64)
      (block $done
        (loop $again
          (br_if $done (i64.ge_u (local.get $i) (local.get 0)))
          (local.set $i (i64.add (local.get $i) (i64.const 1)))
          (br $again)))
      (local.get $i))
    (func (export "forever") (result i32)
      (loop $again (br $again))
      (i32.const 0))
    (func (export "grow") (param i32) (result i32)
      (memory.grow (local.get 0))))
  (core instance $i (instantiate $m))
  (func $spin (param "n" u64) (result u64) (canon lift (core func $i "spin")))
  (func $forever (result u32) (canon lift (core func $i "forever")))
  (func $grow (param "pages" u32) (result s32) (canon lift (core func $i "grow")))
  (instance $probe
    (export "spin" (func $spin))
    (export "forever" (func $forever))
    (export "grow" (func $grow)))
  (export "dexter:probe/probe@0.1.0" (instance $probe)))
