// Visibility toward a projector (structured light, light striper): the ray from a camera hit
// toward the projector's centre, or a disabled ray (finite origin, empty interval) on a miss.

fn shadow_ray_to(camera_ray: Ray, h: Hit, towards: vec3<f32>) -> Ray {
    if h.prim == NO_HIT {
        return Ray(camera_ray.origin, 0.0, camera_ray.dir, 0.0);
    }
    let p = camera_ray.origin + camera_ray.dir * h.t;
    let v = towards - p;
    let dist = length(v);
    return Ray(p + h.normal * 1e-4, 0.0, v / max(dist, 1e-9), dist - 2e-4);
}
