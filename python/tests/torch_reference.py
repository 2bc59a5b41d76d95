"""The torch references that the float64 and the float32 comparisons share."""

import torch


def flat_grad(model):
    return torch.cat([p.grad.reshape(-1) for p in model.parameters()])


def torch_maml_step(model, sets, inner_lr, inner_steps, outer_lr, second_order, loss_fn):
    """The reference: functional MAML with create_graph=True (or plain first-order)."""
    params = list(model.parameters())
    names = [n for n, _ in model.named_parameters()]
    outer = torch.optim.Adam(params, lr=outer_lr)
    outer.zero_grad()
    losses = []
    for sx, sy, qx, qy in sets:
        fast = params
        for _ in range(inner_steps):
            out = torch.func.functional_call(model, dict(zip(names, fast)), (torch.from_numpy(sx),))
            grads = torch.autograd.grad(loss_fn(out, torch.from_numpy(sy)), fast, create_graph=second_order)
            fast = [p - inner_lr * g for p, g in zip(fast, grads)]
        out = torch.func.functional_call(model, dict(zip(names, fast)), (torch.from_numpy(qx),))
        losses.append(loss_fn(out, torch.from_numpy(qy)))
    meta_loss = torch.stack(losses).mean()
    meta_loss.backward()
    meta_grad = flat_grad(model).clone()
    outer.step()
    return meta_loss.item(), meta_grad
