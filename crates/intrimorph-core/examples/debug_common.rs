use intrimorph_core::Mesh;
fn read(path: &str) -> Mesh {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<usize> = lines
        .next()
        .unwrap()
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    let mut positions = Vec::new();
    for _ in 0..head[0] {
        let v: Vec<f64> = lines
            .next()
            .unwrap()
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        positions.push([v[0], v[1], v[2]]);
    }
    let (mut offsets, mut corners) = (vec![0i64], Vec::new());
    for _ in 0..head[1] {
        for x in lines.next().unwrap().split_whitespace() {
            corners.push(x.parse::<i64>().unwrap());
        }
        offsets.push(corners.len() as i64);
    }
    Mesh::from_csr(positions, &offsets, &corners).unwrap().0
}
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (a, b) = (read(&args[1]), read(&args[2]));
    match intrimorph_core::common::correspond(&a, &b, 60) {
        Ok((_, r)) => println!("{r:?}"),
        Err(e) => println!("{e}"),
    }
}
